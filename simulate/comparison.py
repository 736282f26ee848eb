"""Table 3 and Fig. 3: a set of laws on every case of a robot's scenario, side by side.

Plants: `pinocchio` (the Python loop, simulate/loop.py, Pinocchio's aba), `c` (the native loop,
simulate/c_plant.py, the generated plant) and `mujoco` (simulate/mujoco_plant.py). With the
Python reference controller (`backend="python"`) only the Pinocchio plant applies.
"""

from __future__ import annotations

import csv
import multiprocessing
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from smcgen.derive.errors import ModelError
from smcgen.derive.robot import RobotModel
from smcgen.laws import paper_pair, registry

from .loop import LOST_FLOOR_DEG, Diverged, PlantDiverged, Run, make_controller, simulate
from .scenario import Scenario, load_scenario
from .world import build_world

PLANTS = ("pinocchio", "c", "mujoco")


@dataclass
class Comparison:
    model: RobotModel
    runs: list[Run | Diverged]
    plant: str = "pinocchio"
    scenario: Scenario | None = None

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"model": self.model.name, "plant": self.plant,
                               "runs": [r.metrics() for r in self.runs]}
        drives = self.scenario.world.actuators if self.scenario else None
        out["actuators"] = list(drives.elements) if drives is not None else None
        if self.scenario and self.scenario.reference:  # the scenario's published figures
            out["reference"] = {"source": self.scenario.reference_source, "figures": [
                {"case": s, "controller": c, "rms_error_deg": e, "rms_torque_nm": t}
                for (s, c), (e, t) in sorted(self.scenario.reference.items())]}
        return out


_Job = tuple[RobotModel, Scenario, int, str, str, str, "float | None", "Path | None",
             RobotModel]


def run_one(job: _Job) -> Run | Diverged:
    """One run: the world of `model`'s scenario case, driven by the controller of `ctrl` (the
    same model, or another with the same kinematics, e.g. an identified one); a plant that
    diverges is a row that says so."""
    try:
        return _run_one(job)
    except PlantDiverged as exc:
        return Diverged(subject=job[2], controller=job[3], at=exc.t)


def _run_one(job: _Job) -> Run:
    world_model, scenario, case, law, backend, plant, duration, generated, ctrl = job
    world = build_world(world_model, scenario.world, scenario.case(case))
    if plant == "c":
        from .c_plant import CLoop

        return CLoop(ctrl, generated).run(world, scenario.exercise, law, duration=duration)
    if plant == "mujoco":
        from .mujoco_plant import MujocoPlant

        return MujocoPlant(ctrl, world).run(
            scenario.exercise, make_controller(ctrl, law, backend, generated), law,
            duration=duration)
    return simulate(ctrl, world, scenario.exercise,
                    make_controller(ctrl, law, backend, generated), law, duration)


def run_comparison(model: RobotModel, subjects: str = "all", controllers: str = "both",
                   backend: str = "c", duration: float | None = None,
                   plot_dir: str | None = None, csv_dir: str | None = None,
                   progress: Callable[[str], None] | None = None,
                   generated: Path | None = None, plant: str = "pinocchio",
                   scenario: Scenario | None = None,
                   controller_model: RobotModel | None = None) -> Comparison:
    """Both controllers on the cases of `model`'s scenario. With `controller_model`, the
    worlds are still `model`'s but the controllers are generated from the other model (its
    code in `generated`): a model identified from data, against the truth it was taken from."""
    scenario = scenario or load_scenario(model)
    ctrl = controller_model or model
    if controller_model is not None:
        same_kinematics(model, controller_model)
    if subjects != "all" and not subjects.isdigit():
        raise ModelError(scenario.path or "(generic scenario)", "--subject",
                         f"'{subjects}' is not a case number or 'all'")
    cases = ([c.number for c in scenario.cases] if subjects == "all"
             else [scenario.case(int(subjects)).number])
    laws = choose_laws(ctrl, controllers)
    if plant == "mujoco" and scenario.world.actuators is not None:
        raise ModelError(scenario.path or "(generic scenario)", "--plant",
                         "the MuJoCo plant has ideal drives only: MuJoCo has no three-segment "
                         "spring, backlash or angle-dependent ripple, and the parts it could "
                         "express (a linear spring, a first-order actuator filter, the delay) "
                         "are not built (use --plant c or pinocchio)")
    if backend == "python" and plant != "pinocchio":
        raise ModelError(model.path, "--plant", "the Python reference controller runs on the "
                         "Pinocchio plant only")
    if plant == "c":  # build once, before the workers load the library
        from .c_plant import build as build_loop

        build_loop(ctrl, generated)
        if scenario.world.actuators is not None:  # a step the drives are stable and exact at
            from dataclasses import replace

            from .actuated import MAX_SUBSTEPS
            from .c_plant import CLoop
            from .integration import driven_substeps

            worlds = [build_world(model, scenario.world, scenario.case(s)) for s in cases]
            choice = driven_substeps(CLoop(ctrl, generated), worlds, scenario.exercise,
                                     model.controller.sample_time, MAX_SUBSTEPS,
                                     duration=min(duration or 2.0, 2.0))
            scenario = replace(scenario, world=replace(scenario.world,
                                                       substeps=choice.substeps))
    elif backend == "c":
        from smcgen.bindings.runtime import build

        build(ctrl, generated=generated)
    jobs = [(model, scenario, s, law, backend, plant, duration, generated, ctrl)
            for s in cases for law in laws]
    report = progress or (lambda _m: None)
    runs: list[Run] = []
    ctx = multiprocessing.get_context("fork")
    with ProcessPoolExecutor(max_workers=min(2, len(jobs)), mp_context=ctx) as pool:
        for run in pool.map(run_one, jobs):
            report(f"case {run.subject}, {run.controller} done")
            runs.append(run)
    result = Comparison(model, runs, plant, scenario)
    if csv_dir:
        write_csv(result, Path(csv_dir))
    if plot_dir:
        from .plots import plot_fig3

        plot_fig3([r for r in runs if isinstance(r, Run)], model, Path(plot_dir), scenario)
    return result


def choose_laws(model: RobotModel, spec: str) -> list[str]:
    """The laws `--controller` names: "all" (every law of the model's set that tracks a
    trajectory), "both" (the paper's two), one law or a comma-separated list."""
    assert model.controller is not None
    held = model.controller.laws
    if spec == "all":
        names = [law for law in held if registry()[law].tracks]
    elif spec == "both":
        names = list(paper_pair())
    else:
        names = [x.strip() for x in spec.split(",") if x.strip()]
    missing = [x for x in names if x not in held]
    if missing or not names:
        raise ModelError(model.path, "--controller", f"'{', '.join(missing) or spec}' is not a "
                         f"law of the model's controller ({', '.join(held)}; or all, both): "
                         "[controller] laws chooses them")
    return names


def same_kinematics(model: RobotModel, other: RobotModel) -> None:
    """Refuse a controller model whose joints are not the world's (another robot)."""
    import numpy as np
    from smcgen.derive.kinematics import build_chain

    a, b = build_chain(model), build_chain(other)
    same = (model.n == other.n and a.kinds == b.kinds and all(
        np.allclose(x.R, y.R, atol=1e-12) and np.allclose(x.p, y.p, atol=1e-12)
        for x, y in zip(a.placements + a.to_link, b.placements + b.to_link, strict=True)))
    if not same:
        raise ModelError(other.path, "joints", f"not the kinematics of {model.name}: a "
                         "controller model must describe the same joints as the world")


def write_csv(result: Comparison, folder: Path) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    n = result.model.n
    for run in result.runs:
        if isinstance(run, Diverged):
            continue
        label = (result.scenario.case_label(run.subject) if result.scenario
                 else f"case {run.subject}").replace(" ", "")
        path = folder / f"{result.model.name}_{label}_{run.controller}.csv"
        with path.open("w", newline="") as fh:
            w = csv.writer(fh)
            cols = ["t", "status"] + [f"{p}_{i}" for p in ("q", "q_meas", "q_d", "v", "qd_d",
                                                          "tau") for i in range(n)]
            w.writerow(cols)
            for k in range(run.t.size):
                w.writerow([f"{run.t[k]:.6f}", run.status[k]] + [
                    f"{x:.10g}" for arr in (run.q, run.q_meas, run.q_d, run.v, run.qd_d, run.tau)
                    for x in arr[k]])


def failures(result: Comparison) -> list[str]:
    """One line per run that diverged or lost the arm: what `smcgen simulate` exits 1 on. A law
    of the generated set that loses the arm in its own scenario is a finding about that law and
    those gains, never a figure to read past."""
    lines = []
    for r in result.runs:
        m = r.metrics()
        label = (result.scenario.case_label(r.subject) if result.scenario
                 else f"case {r.subject}")
        if m["diverged_at_s"] is not None:
            lines.append(f"{r.controller} in {label}: the plant diverged at t = "
                         f"{m['diverged_at_s']:.3f} s")
        elif m["lost"]:
            worst = max(m["max_error_deg"].items(), key=lambda kv: kv[1])
            lines.append(f"{r.controller} in {label}: lost the arm (joint {worst[0]} "
                         f"{worst[1]:.1f} deg from its reference, saturated "
                         f"{m['saturated_share']:.0%} of the samples)")
    hint = estimator_hint(result)
    return lines + ([hint] if lines and hint else [])


def estimator_hint(result: Comparison) -> str | None:
    """Why backward differences may be what lost it: one encoder count, differenced twice over
    td, is an acceleration the TDE and the second-order surfaces take as real."""
    import numpy as np

    ctrl, sc = result.model.controller, result.scenario
    if ctrl is None or sc is None or ctrl.estimator != "backward":
        return None
    w = sc.world
    count = float(np.max(2 * np.pi / (w.encoder_counts * np.asarray(w.gear_ratio))))
    return (f"estimator = \"backward\": one count of the scenario's encoders ({count:.2g} rad) "
            f"differenced twice over td = {ctrl.sample_time:g} s reads as "
            f"{count / ctrl.sample_time**2:.3g} rad/s^2 of acceleration; estimator = "
            "\"lowpass\" filters it (docs/design.md, Estimator)")


def print_table(result: Comparison) -> None:
    """Table 3 analogue with the scenario's published figures beside (the paper's, for
    ETS-MARSE) and the proposed/SOSMC ratios. A run that diverged or strayed further than the
    motion itself is flagged, and no ratio is formed with it."""
    sc = result.scenario
    paper = sc.reference if sc else {}
    order = {law: i for i, law in enumerate(result.model.controller.laws)} \
        if result.model.controller else {}
    by = {(r.subject, r.controller): r.metrics() for r in result.runs}
    by = dict(sorted(by.items(), key=lambda kv: (kv[0][0], order.get(kv[0][1], 99))))
    what = ("Table 3 analogue" if paper else "Closed-loop comparison") + f" ({result.plant} plant)"
    print(f"{what}: RMS over the exercised joints and all samples (definitions in "
          "simulate/loop.py)")
    if sc is not None and not sc.path:
        print(f"scenario: the generic one ({result.model.name} has no scenario file beside its "
              f"model): {sc.exercise.describe()}; no published figures to compare with")
    if sc is not None:
        stable = max(build_world(result.model, sc.world, sc.case(s)).stable_substeps
                     for s in {r.subject for r in result.runs})
        if stable > sc.world.substeps:
            print(f"integration: RK4 at td/{stable}, not the scenario's td/{sc.world.substeps}: "
                  "the friction at rest is too stiff for a coarser step (docs/simulation.md)")
    ref_head = f" {'paper':>8}" if paper else ""
    print(f"{'case':>10} {'controller':>15} {'rms err (deg)':>14}{ref_head} "
          f"{'rms tau (N m)':>14}{ref_head} {'|dtau| (N m)':>12} {'>50 Hz':>8} {'sat':>6}  flag")
    for (s, c), m in by.items():
        label = sc.case_label(s) if sc else f"case {s}"
        if m["diverged_at_s"] is not None:
            print(f"{label:>10} {c:>15}  DIVERGED: the plant left the finite numbers at t = "
                  f"{m['diverged_at_s']:.3f} s")
            continue
        pe, pt = ((f" {x:>8.4f}" for x in paper[(s, c)]) if (s, c) in paper
                  else ((f" {'-':>8}",) * 2 if paper else ("", "")))
        ch = m["chattering"]
        flag = "LOST" if m["lost"] else ""
        print(f"{label:>10} {c:>15} {m['rms_error_deg']:>14.4f}{pe} {m['rms_torque_nm']:>14.4f}"
              f"{pt} {ch['mean_abs_dtau_nm']:>12.2e} {ch['power_above_50hz']:>8.2%}"
              f" {m['saturated_share']:>6.1%}  {flag}")
    if any(m["lost"] and m["diverged_at_s"] is None for m in by.values()):
        print("LOST: an exercised joint ended further from its reference than the exercise moves "
              f"it (or {LOST_FLOOR_DEG:g} deg): these figures describe no tracking")
    known, proposed = registry(), paper_pair()[0]
    for s in sorted({s for s, _ in by}):  # the proposed law against each other one
        for other in [c for t, c in by if t == s and c != proposed]:
            if (s, proposed) not in by:
                break
            a, b = by[(s, proposed)], by[(s, other)]
            if a["lost"] or b["lost"] or a["diverged_at_s"] is not None \
                    or b["diverged_at_s"] is not None:
                continue
            name = known[other].short if other in known else other
            line = (f"{sc.case_label(s) if sc else s}: proposed/{name} error "
                    f"{a['rms_error_deg'] / b['rms_error_deg']:.3f}, torque "
                    f"{a['rms_torque_nm'] / b['rms_torque_nm']:.3f}")
            if (s, proposed) in paper and (s, other) in paper:
                pe = paper[(s, proposed)][0] / paper[(s, other)][0]
                pt = paper[(s, proposed)][1] / paper[(s, other)][1]
                line += f" (paper {pe:.3f}, {pt:.3f})"
            print(line)
    if sc is not None:
        for case in sc.cases:
            if any(k[0] == case.number for k in by):
                print(f"{sc.case_label(case.number)}: {case.note}")
    if paper and sc:
        print(f"paper: {sc.reference_source}")
