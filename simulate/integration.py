"""The native loop's integration step, chosen from a stated accuracy criterion.

The plant is integrated by RK4 with `substeps` steps per sampling period. What the controller
sees of the plant is an encoder count, so the criterion is in counts: the largest error one
sample of integration leaves in any joint, against the same sample integrated 80 times finer
from the same state and torque, must stay below TOLERANCE_COUNTS of that joint's count. The
error is measured along closed-loop runs of the exercise in the worlds a campaign draws (the
stiffest friction and lightest links among them set it), and the smallest step count that meets
the criterion is used. RK4's error falls as h^5, so a step far inside the criterion costs time
and buys nothing a sensor could see.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .world import World

TOLERANCE_COUNTS = 1e-3  # largest per-sample integration error, in encoder counts
REFERENCE_SUBSTEPS = 80  # the finer integration the error is measured against
CANDIDATES = (1, 2, 3, 4, 5, 6, 8, 10, 16, 20, 40)
SAMPLES_PER_RUN = 400  # states along each run the error is measured at


@dataclass(frozen=True)
class StepChoice:
    substeps: int
    error_counts: float  # the largest per-sample error found at `substeps`, in counts
    worlds: int
    samples: int
    reference: int = REFERENCE_SUBSTEPS  # the finer integration it was judged against

    def describe(self, td: float) -> str:
        return (f"RK4 at td/{self.substeps} ({td / self.substeps * 1e6:.4g} us): largest "
                f"per-sample error {self.error_counts:.2g} encoder counts against td/"
                f"{self.reference} over {self.worlds} drawn worlds x {self.samples} samples "
                f"(criterion <= {TOLERANCE_COUNTS:g} counts)")


def per_sample_error(loop, world: World, states: list[tuple], td: float, substeps: int,
                     fine: list[np.ndarray]) -> float:
    """The largest error of one sample at `substeps`, in counts of each joint's encoder."""
    w = replace(world, substeps=substeps)
    worst = 0.0
    for (q, v, tau, t), q_fine in zip(states, fine, strict=True):
        q_s, _ = loop.advance(w, q, v, tau, t, td / w.substeps)
        worst = max(worst, float(np.max(np.abs(q_s - q_fine) / world.resolution)))
    return worst


def choose_substeps(loop, worlds: list[World], exercise, td: float,
                    duration: float | None = None,
                    tolerance: float = TOLERANCE_COUNTS) -> StepChoice:
    """The fewest RK4 steps per sample that meet the criterion in every world of `worlds`
    (each run closed-loop at its own substeps to find the states a campaign meets)."""
    cases = []
    floor = max(w.stable_substeps for w in worlds)
    reference = max(reference_substeps(w) for w in worlds)
    for world in worlds:
        run = loop.run(world, exercise, "nsotsmc", duration=duration)
        picks = np.linspace(0, run.t.size - 2, SAMPLES_PER_RUN).astype(int)
        states = [(run.q[k], run.v[k], run.tau[k], k * td) for k in picks]
        fine_world = replace(world, substeps=reference)
        fine = [loop.advance(fine_world, q, v, tau, t, td / reference)[0]
                for q, v, tau, t in states]
        cases.append((world, states, fine))
    for sub in [floor, *(c for c in CANDIDATES if c > floor)]:
        error = max(per_sample_error(loop, w, s, td, sub, f) for w, s, f in cases)
        if error <= tolerance:
            return StepChoice(sub, error, len(worlds), SAMPLES_PER_RUN, reference)
    return StepChoice(max(CANDIDATES[-1], floor), error, len(worlds), SAMPLES_PER_RUN,
                      reference)


def reference_substeps(world: World) -> int:
    """The finer integration a step is judged against: REFERENCE_SUBSTEPS, or as many times
    finer than the world's stable step where friction makes that the larger."""
    return max(REFERENCE_SUBSTEPS, 8 * world.stable_substeps)


def driven_substeps(loop, worlds: list[World], exercise, td: float, limit: int,
                    duration: float | None = None) -> StepChoice:
    """The scenario's step with drives, doubled until the criterion holds in every world of
    `worlds` or `limit` RK4 steps per sample are reached. A step at which the closed loop
    diverges counts as an infinite error (a current loop of 10 kHz, a stiff gear: it is the
    integrator that is unstable, not the plant), so it is refined like any other."""
    sub = worlds[0].substeps
    while True:
        worst = max(driven_step_error(loop, replace(w, substeps=sub), exercise, td,
                                      duration=duration).error_counts for w in worlds)
        if worst <= TOLERANCE_COUNTS or sub >= limit:
            return StepChoice(sub, worst, len(worlds), SAMPLES_PER_RUN)
        sub = min(2 * sub, limit)


def driven_step_error(loop, world: World, exercise, td: float, law: str = "nsotsmc",
                      duration: float | None = None, substeps: int | None = None) -> StepChoice:
    """The criterion for a world with drives (its state is (q, v, theta, omega, tau_m)): the
    largest per-sample error of q and of the rotor theta at the world's substeps, in counts,
    against REFERENCE_SUBSTEPS, at SAMPLES_PER_RUN states of a closed-loop run."""
    from .loop import PlantDiverged

    assert world.drives is not None
    sub = substeps or world.substeps
    try:
        run = loop.run(replace(world, substeps=sub), exercise, law, duration=duration)
    except PlantDiverged:  # the fixed step is unstable for this drive: no criterion can hold
        return StepChoice(sub, float("inf"), 1, SAMPLES_PER_RUN)
    n, delay = world.model.n, world.drives.delay
    picks = np.linspace(delay, run.t.size - 2, SAMPLES_PER_RUN).astype(int)
    fine_world = replace(world, substeps=reference_substeps(world))
    coarse_world = replace(world, substeps=sub)
    worst = 0.0
    for k in picks:
        x = np.concatenate([run.q[k], run.v[k], run.drive[k]])
        tau = run.tau[k - delay]  # the command the drive holds over sample k
        fine = loop.advance_driven(fine_world, x, tau, k * td, td / fine_world.substeps)
        coarse = loop.advance_driven(coarse_world, x, tau, k * td, td / coarse_world.substeps)
        for part in (slice(0, n), slice(2 * n, 3 * n)):
            worst = max(worst, float(np.max(np.abs(coarse[part] - fine[part])
                                            / world.resolution)))
    return StepChoice(sub, worst, 1, SAMPLES_PER_RUN)
