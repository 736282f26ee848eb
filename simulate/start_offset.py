"""The start-offset case: a reference that does not begin where the arm is.

The arm is at rest at `start` when the controller is initialised; the reference begins `offset`
away from it and already moving at `velocity` (a sinusoid about start + offset: smooth up to
jerk, as the laws need). What the person attached to the robot must feel (docs/design.md,
"Start and recovery"): the arm never travels away from the reference, the error grows beyond
its initial size only by what the arm's own acceleration from rest costs, and it has settled
within a degree half a second later.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from smcgen.contract import SATURATED
from smcgen.derive.robot import RobotModel

from .loop import ControllerLike, Run, simulate
from .world import World

SETTLE = 0.5  # s: the error is judged from then on
FAR = 0.25  # the arm moving away is counted while the error exceeds this share of the initial


@dataclass(frozen=True)
class StartOffset:
    """What `simulate` reads of an exercise: the start, the joints judged and the reference."""

    start: np.ndarray  # rad: the arm, at rest, when the controller is initialised
    offset: np.ndarray  # rad: q_d(0) - start
    velocity: np.ndarray  # rad/s: qd_d(0)
    joints: tuple[int, ...]
    labels: tuple[str, ...]
    duration: float = 1.5
    omega: float = np.pi  # rad/s of the sinusoid

    def table(self, td: float, steps: int) -> np.ndarray:
        """(steps, 4, n): q_d, qd_d, qdd_d, qddd_d at t = k td."""
        t = np.arange(steps)[:, None] * td
        w, a = self.omega, self.velocity / self.omega
        s, c = np.sin(w * t), np.cos(w * t)
        out = np.empty((steps, 4, self.start.size))
        out[:, 0] = self.start + self.offset + a * s
        out[:, 1] = a * w * c
        out[:, 2] = -a * w * w * s
        out[:, 3] = -a * w**3 * c
        return out


def case(model: RobotModel, start: np.ndarray, size: float = 0.2, speed: float = 0.6,
         away: bool = True, signs: np.ndarray | None = None,
         duration: float = 1.5) -> StartOffset:
    """Every joint `size` rad from the reference at `start`, the reference moving at `speed` rad/s
    away from the arm (`away`) or toward it; `signs` (+-1 per joint) says on which side."""
    n = model.n
    signs = np.ones(n) if signs is None else np.sign(signs)
    offset = size * signs
    return StartOffset(start=np.asarray(start, dtype=float), offset=offset,
                       velocity=(1.0 if away else -1.0) * speed * signs,
                       joints=tuple(range(n)), labels=tuple(j.name for j in model.joints),
                       duration=duration)


def draw(model: RobotModel, rng: np.random.Generator, size: float = 0.2,
         speed: float = 0.6, duration: float = 1.5) -> StartOffset:
    """A drawn case: the posture within the middle half of each joint's range, the side and the
    direction of each joint's offset at random."""
    mid, half = (model.q_max + model.q_min) / 2, (model.q_max - model.q_min) / 2
    start = mid + rng.uniform(-0.5, 0.5, model.n) * np.maximum(half - size - 0.2, 0.0)
    signs = rng.choice([-1.0, 1.0], model.n)
    towards = rng.choice([-1.0, 1.0], model.n)
    return StartOffset(start=start, offset=size * signs, velocity=speed * signs * towards,
                       joints=tuple(range(model.n)),
                       labels=tuple(j.name for j in model.joints), duration=duration)


def excursion(run: Run, offset: StartOffset) -> dict[str, Any]:
    """What the wearer feels, per joint and at worst: the largest error over the initial one,
    how far the arm travelled away from the reference while it was far from it, the largest
    error after SETTLE."""
    j = list(offset.joints)
    e = run.q[:, j] - run.q_d[:, j]
    e0 = np.abs(offset.offset[j])
    td = float(run.t[1] - run.t[0])
    away = np.where(np.abs(e) > FAR * e0, np.maximum(np.sign(e) * run.v[:, j], 0.0), 0.0)
    late = run.t >= SETTLE
    ratio = np.abs(e).max(axis=0) / e0
    return {
        "max_error_ratio": float(ratio.max()),
        "max_error_ratio_by_joint": ratio.round(4).tolist(),
        "moved_away_deg": float(np.degrees(away.sum(axis=0) * td).max()),
        "settled_error_deg": float(np.degrees(np.abs(e[late]).max())) if late.any() else None,
        "saturated_share": float(np.mean(run.status == SATURATED)),
    }


def run_start_offset(model: RobotModel, world: World, offset: StartOffset,
                     controller: ControllerLike, label: str) -> tuple[Run, dict[str, Any]]:
    run = simulate(model, world, offset, controller, label, duration=offset.duration)
    return run, excursion(run, offset)


def controller(model: RobotModel, law: str, precision: str = "double",
               generated: Path | None = None) -> ControllerLike:
    """The generated C controller of `law` in `precision`."""
    from smcgen.bindings.runtime import Controller, load

    return Controller(load(model, precision, generated=generated), law=law)


def nominal_world(model: RobotModel) -> World:
    """The model itself as the plant (no parameter error, payload or disturbance), with the
    generic scenario's encoders and drives: the start judged on its own."""
    from dataclasses import replace

    from .scenario import generic_scenario
    from .world import build_world

    n = model.n
    generic = generic_scenario(model)
    spec = replace(generic.world, mass_error=np.zeros(n), com_error=np.zeros(n),
                   armature_error=np.zeros(n), dis_amplitude=np.zeros(n), payloads=())
    return build_world(model, spec, generic.cases[0])


def approach_error(model: RobotModel, offset: StartOffset, t: np.ndarray) -> np.ndarray:
    """(len(t), n): the error of an arm that tracks the approach perfectly from rest: the
    approach's own offset (oracle/reference.py's Approach, the model's default gains). What the
    error must grow by when the reference moves away from an arm at rest."""
    from smcgen.oracle.reference import Approach

    g = model.controller.gains
    error0 = np.stack([-offset.offset, -offset.velocity, np.zeros(model.n)])
    rate = Approach.anchor(error0, float(g["approach_rate"]), np.asarray(g["approach_speed"]))
    return np.array([(Approach.advance(error0, rate, float(x)) if x > 0 else error0)[0]
                     for x in t])


# What `smcgen simulate --start-offset` fails on: travelling away from the reference by more
# than 5 % of the initial error (0.57 deg of 0.2 rad) while far from it. The inner loop's own
# wiggle at the start reads up to 0.29 deg on ETS-MARSE; the reaching phase it replaced, 15 deg.
MOVED_AWAY_LIMIT_DEG = float(np.degrees(0.05 * 0.2))


def run_cases(model: RobotModel, laws: tuple[str, ...], count: int, seed: int = 1,
              generated: Path | None = None, scenario: Any = None) -> list[dict[str, Any]]:
    """`count` drawn start offsets on the scenario's first world, each law on each, in the
    native loop: one row per run."""
    from .c_plant import CLoop
    from .scenario import load_scenario
    from .world import build_world

    scenario = scenario or load_scenario(model)
    world = build_world(model, scenario.world, scenario.cases[0])
    loop = CLoop(model, generated)
    rows = []
    for i in range(count):
        c = draw(model, np.random.default_rng([seed, i]))
        for law in laws:
            f = excursion(loop.run(world, c, law, duration=c.duration), c)
            rows.append({"case": i + 1, "law": law, **f, "start": c.start.tolist(),
                         "offset": c.offset.tolist(), "velocity": c.velocity.tolist()})
    return rows


def print_cases(rows: list[dict[str, Any]]) -> None:
    print("start offset: every joint 0.2 rad off the reference, which moves at 0.6 rad/s toward "
          "or away from the arm (drawn per joint); the arm at rest at a drawn posture")
    print(f"{'case':>4} {'controller':>16} {'max|e|/|e0|':>12} {'moved away':>11} "
          f"{'after 0.5 s':>12} {'saturated':>10}  verdict")
    for r in rows:
        ok = r["moved_away_deg"] < MOVED_AWAY_LIMIT_DEG
        print(f"{r['case']:>4} {r['law']:>16} {r['max_error_ratio']:>12.3f} "
              f"{r['moved_away_deg']:>9.3f} ° {r['settled_error_deg']:>10.3f} ° "
              f"{r['saturated_share']:>10.1%}  {'pass' if ok else 'FAIL: moved away'}")
    print("moved away: how far the arm travelled away from the reference while more than a "
          f"quarter of the initial error from it (fails at {MOVED_AWAY_LIMIT_DEG} deg)")
