"""The `smcgen` command: generate, import, urdf, mjcf, verify, simulate, faults, fuzz, campaign,
excite, record, identify, identify-loop, bench, scaling, and `run` (the main job).

Bad input ends in one line `smcgen: error: FILE: FIELD: REASON` and exit code 2, no traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import sys
import time
from collections.abc import Callable, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from smcgen import __version__, paths
from smcgen.derive.errors import ModelError
from smcgen.fileio.atomic import replace_file
from smcgen.laws import LawError


def _console():
    from rich.console import Console

    return Console(stderr=True)


@contextmanager
def _progress(label: str, enabled: bool = True):
    """A spinner with the current stage; yields a callback taking a message."""
    if not enabled or not sys.stderr.isatty():
        yield lambda _msg: None
        return
    with _console().status(label) as status:
        yield lambda msg: status.update(f"{label}: {msg}")


def _load(path: str):
    """A model file, or the name of a shipped robot (`smcgen generate ets_marse`)."""
    from smcgen.api import load

    return load(path)


def _load_controlled(path: str, args: argparse.Namespace | None = None):
    """A model with a [controller] section, for the commands that run the controller; the
    sizes `args` set are checked against it before any work."""
    model = _load(path)
    if model.controller is None:
        raise ModelError(model.path, "controller", "the model has no [controller] section: it is "
                         "dynamics-only (generate and verify work; add one to simulate, inject "
                         "faults, fuzz or bench the controller)")
    if args is not None:
        _check_sizes(args, model)
    return model


def _check_sizes(args: argparse.Namespace, model) -> None:
    """Every size an option sets, bounded before any work (derive/bounds.py)."""
    from smcgen.derive import bounds

    td = model.controller.sample_time
    if getattr(args, "duration", None):
        bounds.check_samples("--duration", "(option)", args.duration, td)
    if getattr(args, "runs", None):
        bounds.check_count("--runs", "(option)", args.runs, bounds.MAX_RUNS, "runs")
    if getattr(args, "substeps", None):
        bounds.check_count("--substeps", "(option)", args.substeps, bounds.MAX_SUBSTEPS,
                           "integration steps per sample")
    if getattr(args, "harmonics", None):
        bounds.check_count("--harmonics", "(option)", args.harmonics, bounds.MAX_HARMONICS,
                           "harmonics")
    if getattr(args, "period", None) and getattr(args, "periods", None):
        bounds.check_samples("--period", "(option)", args.period * args.periods, td)


def _generated(args: argparse.Namespace) -> Path | None:
    """The folder of generated code a command builds and checks (default generated/<robot>)."""
    return Path(args.generated) if getattr(args, "generated", None) else None


def _add_scenario(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", metavar="FILE",
                   help="scenario file (default: scenarios/<model file's name> beside the model, "
                        "else a generic scenario)")


def _add_generated(p: argparse.ArgumentParser) -> None:
    p.add_argument("--generated", metavar="DIR",
                   help="folder of generated code to use (default generated/<robot>, as "
                        "written by 'smcgen generate'; pass what 'generate --out' wrote)")


def _check_output(path: str | None, option: str, folder: bool) -> None:
    """Refuse, before any work, an output option naming a folder where a file goes (or the
    other way round), or a path under an existing file."""
    if not path:
        return
    p = Path(path)
    if p.exists() and p.is_dir() != folder:
        raise ModelError(path, option, "is a file; give a folder" if folder
                         else "is a folder; give a file name")
    parent = next((a for a in p.absolute().parents if a.exists()), None)
    if parent is not None and not parent.is_dir():
        raise ModelError(path, option, f"{parent} is a file, not a folder")
    if parent is not None and not os.access(parent, os.W_OK | os.X_OK):
        raise ModelError(path, option, f"{parent} is not a folder this user can write in")


def _write_json(path: str | None, data: dict[str, Any]) -> None:
    if path:
        replace_file(Path(path), json.dumps(data, indent=2, sort_keys=True) + "\n")


def cmd_generate(args: argparse.Namespace) -> int:
    from smcgen.codegen.generate import generate
    from smcgen.fileio.folder import stale_diff, write

    model = _load(args.model)
    out = Path(args.out) if args.out else paths.default_generated(model.name)
    t0 = time.perf_counter()
    with _progress(f"generating {model.name}") as step:
        gen = generate(model, progress=step, kernels=args.kernels)
    elapsed = time.perf_counter() - t0
    if args.check:
        diff = stale_diff(gen.files, out)
        if diff:
            sys.stdout.write(diff)
            print(f"smcgen: {out} is stale for {args.model}: run 'smcgen generate {args.model}'",
                  file=sys.stderr)
            return 1
        print(f"{out}: up to date with {args.model}")
        return 0
    write(gen.files, out, model.name)
    flops = gen.flops("ctrl_dyn") if any(k.name == "ctrl_dyn" for k in gen.kernels) else 0
    print(f"wrote {len(gen.files)} files, {gen.total_bytes / 1024:.1f} KiB, to {out} "
          f"in {elapsed:.2f} s; controller dynamics (M0, df/dt): {flops} flops")
    if model.snapped:
        print(f"{len(model.snapped)} angle(s) within {model.snap_tolerance:g} rad of a multiple of "
              "pi/2 taken as "
              f"exact: {', '.join(model.snapped)}")
    return 0


def cmd_urdf(args: argparse.Namespace) -> int:
    from smcgen.derive.urdf import to_urdf

    model = _load(args.model)
    _refuse_existing(args.output, args.force)
    replace_file(Path(args.output), to_urdf(model))
    print(f"wrote {args.output}")
    return 0


def cmd_mjcf(args: argparse.Namespace) -> int:
    from smcgen.simulate.mujoco_plant import model_mjcf, world_mjcf

    model = _load(args.model)
    _refuse_existing(args.output, args.force)
    td = model.controller.sample_time if model.controller else 1e-3
    if args.case is None:
        text = model_mjcf(model, td / 10)
    else:
        from smcgen.simulate.scenario import load_scenario
        from smcgen.simulate.world import build_world

        scenario = load_scenario(model, args.scenario)
        world = build_world(model, scenario.world, scenario.case(args.case))
        text = world_mjcf(model, world, td / world.substeps)
    replace_file(Path(args.output), text)
    print(f"wrote {args.output}")
    return 0


def cmd_import(args: argparse.Namespace) -> int:
    from smcgen.importers.urdf import import_urdf, write_model

    out = Path(args.output)
    if out.exists() and not args.force:  # before the work, and nothing written
        raise ModelError(str(out), "-o", "exists: pass --force to replace it")
    imported = import_urdf(args.urdf, base=args.base, tip=args.tip, name=args.name,
                           gravity=args.gravity, effort=args.effort, velocity=args.velocity)
    write_model(imported, out, force=args.force)
    n = len(imported.joints)
    print(f"wrote {out}: {imported.name}, {n} joints ({', '.join(imported.joints)}), "
          f"{len(imported.frames)} extra frames, tool frame {imported.tool}")
    if imported.locked:
        print(f"locked at 0: {', '.join(imported.locked)}")
    if imported.supplied:
        print(f"drive limits from --effort/--velocity (the URDF has none): "
              f"{', '.join(imported.supplied)}")
    if imported.near_right_angles:
        print(f"rpy angles within 1e-4 rad of a multiple of pi/2, kept as written (write them "
              f"exactly, e.g. \"pi/2\", if that is what they mean: identification needs it): "
              f"{', '.join(imported.near_right_angles)}")
    if imported.nonphysical:
        print(f"kept as the URDF has them, marked nonphysical_inertia (principal moments break "
              f"the triangle inequality; MuJoCo refuses such bodies): "
              f"{', '.join(imported.nonphysical)}")
    print("dynamics only: add a [controller] section to generate the controller; URDF has no "
          "armature (0 written)")
    return 0


def cmd_verify(args: argparse.Namespace) -> int:
    from smcgen.verify.checks import print_report, run_checks

    model = _load(args.model)
    with _progress(f"verifying {model.name}") as step:
        report = run_checks(model, states=args.states, progress=step,
                            generated=_generated(args), loop_seconds=args.loop_seconds)
    print_report(report)
    _write_json(args.json, report.to_json())
    return 0 if report.passed else 1


def cmd_simulate(args: argparse.Namespace) -> int:
    from smcgen.simulate.comparison import print_table, run_comparison
    from smcgen.simulate.scenario import load_scenario

    model = _load_controlled(args.model, args)
    scenario = load_scenario(model, getattr(args, "scenario", None))
    ctrl = getattr(args, "controller_model", None)
    ctrl = _load_controlled(ctrl) if ctrl else None
    with _progress(f"simulating {model.name}") as step:
        result = run_comparison(model, subjects=args.subject, controllers=args.controller,
                                backend=args.backend, duration=args.duration,
                                plot_dir=args.plot, csv_dir=args.csv, progress=step,
                                generated=_generated(args), plant=_plant(args),
                                scenario=scenario, controller_model=ctrl)
    print_table(result)
    _write_json(args.json, result.to_json())
    return 0


def _plant(args: argparse.Namespace) -> str:
    """--plant, by default the native C loop for the C controller and Pinocchio's for the
    Python reference."""
    plant = getattr(args, "plant", None)
    return plant or ("c" if args.backend == "c" else "pinocchio")


def cmd_teach(args: argparse.Namespace) -> int:
    from smcgen.simulate.scenario import load_scenario
    from smcgen.simulate.teach import print_teach, run_teach

    model = _load_controlled(args.model, args)
    scenario = load_scenario(model, args.scenario)
    with _progress("the therapist moves the arm"):
        outcomes = run_teach(model, scenario, generated=_generated(args),
                             duration=args.duration)
    assert scenario.teach is not None
    print_teach(outcomes, scenario.teach)
    _write_json(args.json, {"teach": [o.as_dict() for o in outcomes]})
    return 0 if all(o.refused == 0 for o in outcomes) else 1


def cmd_faults(args: argparse.Namespace) -> int:
    from smcgen.simulate.faults import print_faults, run_faults
    from smcgen.simulate.scenario import load_scenario

    model = _load_controlled(args.model)
    scenario = load_scenario(model, args.scenario)
    with _progress("injecting faults"):
        outcomes = run_faults(model, law=args.controller or model.controller.laws[0],
                              generated=_generated(args),
                              scenario=scenario)
    print_faults(outcomes)
    _write_json(args.json, {"scenarios": [{"name": o.scenario.name,
                                           "description": o.scenario.description,
                                           "passed": o.passed, "failures": o.failures,
                                           **o.figures} for o in outcomes]})
    return 0 if all(o.passed for o in outcomes) else 1


def cmd_fuzz(args: argparse.Namespace) -> int:
    from smcgen.verify.fuzz import build_fuzzer, run_fuzzer

    model = _load_controlled(args.model)
    work = Path(args.work) if args.work else paths.cache_dir() / "fuzz" / model.name
    work.mkdir(parents=True, exist_ok=True)
    exe = build_fuzzer(model, work, fast_math=args.fast_math, generated=_generated(args))
    code, tail = run_fuzzer(exe, args.seconds, work / "corpus")
    print(tail)
    return 0 if code == 0 else 1


def cmd_campaign(args: argparse.Namespace) -> int:
    import time

    from smcgen.simulate.campaign import Options, print_summary, run_campaign, summarise
    from smcgen.simulate.scenario import load_scenario

    model = _load_controlled(args.model, args)
    out = Path(args.out) if args.out else Path.cwd() / "campaign" / model.name
    from smcgen.simulate.comparison import choose_laws

    options = Options(seed=args.seed, duration=args.duration, gain_spread=args.gain_spread,
                      substeps=args.substeps, laws=tuple(choose_laws(model, args.controller)))
    t0 = time.perf_counter()
    try:
        rows = run_campaign(model, args.runs, out, options, scheduler=args.scheduler,
                            workers=args.workers, generated=_generated(args),
                            worker_wait=args.worker_wait,
                            scenario_file=args.scenario, progress=not args.no_progress)
    except KeyboardInterrupt:
        print(f"smcgen campaign: interrupted; the finished runs are kept in {out}: the same "
              "command resumes", file=sys.stderr)
        return 130
    summary = summarise(rows, load_scenario(model, args.scenario))
    print_summary(summary, time.perf_counter() - t0)
    print(f"rows, summary and plots in {out}")
    _write_json(args.json, summary)
    return 0


def _refuse_existing(path: str, force: bool) -> None:
    if Path(path).exists() and not force:  # before the work, and nothing written
        raise ModelError(path, "-o", "exists: pass --force to replace it")


def cmd_excite(args: argparse.Namespace) -> int:
    import numpy as np

    from smcgen.identify.excitation import write_trajectory
    from smcgen.identify.workflow import excite

    model = _load_controlled(args.model, args)
    _refuse_existing(args.output, args.force)
    t0 = time.perf_counter()
    with _progress(f"optimising an excitation for {model.name}"):
        ex = excite(model, harmonics=args.harmonics, period=args.period, periods=args.periods,
                    iterations=args.iterations, seed=args.seed)
    write_trajectory(ex.trajectory, model.controller.sample_time, Path(args.output))
    centre, half, vel = ex.trajectory.bounds()
    print(f"wrote {args.output}: {ex.trajectory.duration:g} s ({args.periods} x {args.period:g} s,"
          f" {args.harmonics} harmonics) at {model.controller.sample_time:g} s, from rest to "
          f"rest at {np.array2string(ex.trajectory.q0, precision=3)} rad")
    print(f"condition number of the scaled base regressor: {ex.condition_start:.4g} (random "
          f"start) -> {ex.condition:.4g} in {time.perf_counter() - t0:.1f} s")
    for j, c, h, v in zip(model.joints, centre, half, vel, strict=True):
        print(f"  {j.name:>22}: {c - h:+.3f} .. {c + h:+.3f} (limits {j.q_min:+.3f} .. "
              f"{j.q_max:+.3f}), |qd| <= {v:.3f} of {j.qd_max:g}")
    return 0


def cmd_record(args: argparse.Namespace) -> int:
    import numpy as np

    from smcgen.identify.excitation import read_trajectory
    from smcgen.identify.record import record, write_recording

    model = _load_controlled(args.model)
    _refuse_existing(args.output, args.force)
    traj = read_trajectory(args.trajectory, model)
    law = args.controller or model.controller.laws[0]
    run, world = record(model, traj, case=args.case, law=law,
                        generated=_generated(args), scenario=args.scenario)
    write_recording(run, model, Path(args.output))
    m = run.metrics()
    print(f"wrote {args.output}: {run.t.size} samples of case {world.subject}'s world tracked by "
          f"{law} (RMS error {m['rms_error_deg']:.3f} deg, peak |tau| "
          f"{np.abs(run.tau).max():.2f} N m)")
    return 0


def cmd_identify(args: argparse.Namespace) -> int:
    from smcgen.identify.model_file import write_identified
    from smcgen.identify.report import print_identification
    from smcgen.identify.workflow import identify_file, parse_torque_constant

    model = _load(args.model)
    _refuse_existing(args.output, args.force)
    if not (math.isfinite(args.coulomb_smoothing) and args.coulomb_smoothing >= 0):
        raise ModelError("--coulomb-smoothing", "(option)", "must be a finite velocity >= 0")
    name = args.name or f"{model.name}_identified"
    from smcgen.derive.model import robot_name_problem

    problem = robot_name_problem(name)
    if problem:
        raise ModelError("--name", "(option)", problem)
    with _progress(f"identifying {model.name}"):
        ident = identify_file(model, args.data, cutoff_hz=args.cutoff,
                              torque_constant=parse_torque_constant(args.torque_constant, model),
                              smoothing=args.coulomb_smoothing)
    out = write_identified(model, ident.estimate, args.data, Path(args.output), name)
    print_identification(ident)
    print(f"wrote {args.output} (robot '{out.name}'): regenerate with 'smcgen generate "
          f"{args.output}'")
    if args.json:
        from smcgen.identify.workflow import base_table

        _write_json(args.json, {"condition": ident.estimate.condition,
                                "rows": ident.estimate.rows,
                                "base": base_table(ident)})
    return 0


def cmd_identify_loop(args: argparse.Namespace) -> int:
    from smcgen.identify.study import print_study, run_study

    model = _load_controlled(args.model, args)
    out = Path(args.out) if args.out else Path.cwd() / "identification" / model.name
    with _progress(f"identification study of {model.name}") as step:
        study = run_study(model, out, harmonics=args.harmonics, period=args.period,
                          periods=args.periods, iterations=args.iterations,
                          duration=args.duration, progress=step)
    print_study(study)
    _write_json(str(out / "study.json"), study.to_json())
    _write_json(args.json, study.to_json())
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    from smcgen.verify.bench import run_bench

    model = _load_controlled(args.model)
    result = run_bench(model, quick=args.quick, generated=_generated(args))
    _write_json(args.json, result)
    return 0


def cmd_scaling(args: argparse.Namespace) -> int:
    from smcgen.verify.scaling import run_scaling

    try:
        dofs = tuple(int(v) for v in args.dofs.split(","))
    except ValueError:
        raise ModelError("--dofs", "(option)", f"'{args.dofs}' is not a list of integers") from None
    if not dofs or any(not 2 <= d <= 20 for d in dofs):
        raise ModelError("--dofs", "(option)", "each chain needs 2 to 20 joints (the most a "
                         "model may have)")
    rows = run_scaling(dofs, quick=args.quick, timing=not args.no_timing)
    _write_json(args.json, {"rows": rows})
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    """The main job: regenerate, build, verify, simulate, print the summary."""
    ns = argparse.Namespace
    steps: list[tuple[str, Callable[[], int]]] = [
        ("generate", lambda: cmd_generate(ns(model=args.model, out=None, check=False,
                                             kernels="all"))),
        ("verify", lambda: cmd_verify(ns(model=args.model, states=args.states, json=None,
                                         loop_seconds=None))),
        ("simulate", lambda: cmd_simulate(ns(model=args.model, subject="all", plant="c",
                                             controller="all", backend="c", duration=None,
                                             plot=args.plot, csv=args.plot, json=args.json))),
    ]
    for name, fn in steps:
        print(f"\n== smcgen {name} ==", flush=True)
        code = fn()
        if code != 0:
            print(f"smcgen run: {name} failed (exit {code})", file=sys.stderr)
            return code
    return 0


def cmd_cache(args: argparse.Namespace) -> int:
    """Where build folders and fuzzing corpora go; --clear removes them."""
    import shutil

    where = paths.cache_dir()
    if args.clear and where.is_dir():
        shutil.rmtree(where)
        print(f"removed {where}")
    else:
        print(where)
    return 0


MODEL_HELP = "a model file, or the name of a shipped robot (ets_marse, puma560, stanford)"


def parser() -> argparse.ArgumentParser:
    summary = " ".join(__doc__.split("\n\n")[0].split())  # the docstring's first paragraph
    p = argparse.ArgumentParser(prog="smcgen", description=summary)
    p.add_argument("--version", action="version", version=f"smcgen {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    g = sub.add_parser("generate", help="write generated/<robot>/ from a model file")
    g.add_argument("model", help=MODEL_HELP)
    g.add_argument("--out", help="output folder (default generated/<robot>)")
    g.add_argument("--check", action="store_true", help="compare only; diff and exit 1 if stale")
    g.add_argument("--kernels", default="all", metavar="PROFILE",
                   help="all (default: every kernel, what verify and the analysis tools use), "
                        "controller (only what the controller calls: G0, ctrl_dyn; for "
                        "firmware), or a comma-separated list of kernels (the controller's are "
                        "always added)")
    g.set_defaults(func=cmd_generate)

    u = sub.add_parser("urdf", help="export the model as URDF")
    u.add_argument("model", help=MODEL_HELP)
    u.add_argument("-o", "--output", required=True)
    u.add_argument("--force", action="store_true", help="replace the output file if it exists")
    u.set_defaults(func=cmd_urdf)

    mj = sub.add_parser("mjcf", help="export the model (or a scenario case's true world) as "
                                     "MuJoCo MJCF")
    mj.add_argument("model", help=MODEL_HELP)
    mj.add_argument("-o", "--output", required=True)
    mj.add_argument("--force", action="store_true", help="replace the output file if it exists")
    mj.add_argument("--case", type=int, help="the true world of this scenario case instead of "
                                             "the model")
    _add_scenario(mj)
    mj.set_defaults(func=cmd_mjcf)

    im = sub.add_parser("import", help="write a model file from a URDF")
    im.add_argument("urdf", help="the URDF file")
    im.add_argument("-o", "--output", required=True, help="the model file to write (.toml)")
    im.add_argument("--base", help="the link the model's base frame is (default: the root)")
    im.add_argument("--tip", help="the last link of the chain; joints off the path are locked "
                                   "at 0 and folded in (needed where the tree branches)")
    im.add_argument("--name", help="the robot's name (default: the URDF's, made an identifier)")
    im.add_argument("--gravity", nargs=3, type=float, metavar=("X", "Y", "Z"),
                    help="m/s^2 in the base link's axes (URDF has none; default 9.81 down the "
                         "root link's -z, the ROS convention)")
    im.add_argument("--effort", type=_duration, metavar="LIMIT",
                    help="N m (N): the drive limit of every joint whose URDF has none (no "
                         "<limit>, or effort=\"0\" as ROS-Industrial writes)")
    im.add_argument("--velocity", type=_duration, metavar="LIMIT",
                    help="rad/s (m/s): the same for velocity limits")
    im.add_argument("--force", action="store_true", help="replace the output file if it exists")
    im.set_defaults(func=cmd_import)

    v = sub.add_parser("verify", help="generated C vs Pinocchio and the Python reference")
    v.add_argument("model", help=MODEL_HELP)
    v.add_argument("--states", type=_positive_int, default=10000)
    v.add_argument("--json")
    v.add_argument("--loop-seconds", type=_duration,
                   help="closed-loop checks over this much of the exercise (default: all)")
    _add_generated(v)
    v.set_defaults(func=cmd_verify)

    s = sub.add_parser("simulate", help="closed-loop comparison of Table 3 and Fig. 3")
    s.add_argument("model", help=MODEL_HELP)
    s.add_argument("--subject", default="all",
                   help="a case number of the scenario (the paper's subjects 1, 2), or all")
    s.add_argument("--controller", default="all", metavar="LAWS",
                   help="all (default: every law of the model's set that tracks a trajectory), "
                   "both (the paper's two), a law, or a comma-separated list")
    s.add_argument("--backend", choices=["c", "python"], default="c",
                   help="the generated C (default) or the Python reference controller")
    s.add_argument("--plant", choices=["c", "pinocchio", "mujoco"],
                   help="the true plant: generated C in a native loop (default with --backend "
                        "c), Pinocchio's aba in the Python loop (default with --backend python) "
                        "or MuJoCo")
    _add_scenario(s)
    s.add_argument("--controller-model", metavar="FILE",
                   help="run the controllers generated from this model (same joints, e.g. one "
                        "written by smcgen identify; its code from --generated, default "
                        "generated/<its robot>) in MODEL's worlds")
    s.add_argument("--duration", type=_duration, help="seconds (default: the whole exercise)")
    s.add_argument("--json")
    s.add_argument("--plot", help="folder for the Fig. 3 PNGs")
    s.add_argument("--csv", help="folder for one CSV per run")
    _add_generated(s)
    s.set_defaults(func=cmd_simulate)

    fa = sub.add_parser("faults", help="fault injection in the closed loop (the scenario's "
                                       "[faults])")
    fa.add_argument("model", help=MODEL_HELP)
    _add_scenario(fa)
    fa.add_argument("--controller", default=None, metavar="LAW",
                    help="a law of the model's set (default its first)")
    fa.add_argument("--json")
    _add_generated(fa)
    fa.set_defaults(func=cmd_faults)

    te = sub.add_parser("teach", help="the teach scenario: the interaction force a therapist "
                                      "feels with the teach law, a passive robot, a stiff hold")
    te.add_argument("model", help=MODEL_HELP)
    _add_scenario(te)
    te.add_argument("--duration", type=_duration, help="seconds (default: the whole exercise)")
    te.add_argument("--json")
    _add_generated(te)
    te.set_defaults(func=cmd_teach)

    fz = sub.add_parser("fuzz", help="libFuzzer on the generated step and kernels")
    fz.add_argument("model", help=MODEL_HELP)
    fz.add_argument("--seconds", type=_positive_int, default=600)
    fz.add_argument("--work", help="folder for the binary and corpus (default: the cache)")
    fz.add_argument("--fast-math", action="store_true", help="build everything with -Ofast")
    _add_generated(fz)
    fz.set_defaults(func=cmd_fuzz)

    ca = sub.add_parser("campaign", help="Monte Carlo campaign of drawn worlds on Dask "
                                         "(resumable)")
    ca.add_argument("model", help=MODEL_HELP)
    ca.add_argument("--runs", type=_positive_int, default=100, help="draws (default 100)")
    ca.add_argument("--scheduler", metavar="ADDRESS",
                    help="a running Dask scheduler (tcp://host:8786); default: a LocalCluster")
    ca.add_argument("--workers", type=_positive_int, default=2,
                    help="LocalCluster worker processes (default 2)")
    ca.add_argument("--worker-wait", type=_duration, default=60.0, metavar="S",
                    help="with --scheduler: seconds to wait for a first worker (default 60)")
    ca.add_argument("--out", metavar="DIR", help="default ./campaign/<robot>")
    ca.add_argument("--seed", type=int, default=1)
    ca.add_argument("--controller", default="both", metavar="LAWS",
                    help="the laws each draw runs: both (default: the paper's two), all (every "
                    "tracking law of the model's set), a law, or a comma-separated list")
    ca.add_argument("--duration", type=_duration, help="seconds per run (default: the whole "
                                                       "exercise)")
    ca.add_argument("--gain-spread", type=_spread, default=0.0,
                    help="also draw phi, lambda, k within +- this fraction (default 0)")
    ca.add_argument("--substeps", type=_positive_int,
                    help="RK4 steps per sample (default: the fewest that keep the integration "
                         "error per sample below 1e-3 encoder counts, chosen and printed)")
    _add_scenario(ca)
    ca.add_argument("--no-progress", action="store_true", help="no progress bar")
    ca.add_argument("--json", help="write the summary here too")
    _add_generated(ca)
    ca.set_defaults(func=cmd_campaign)

    b = sub.add_parser("bench", help="speed and size, side by side with Pinocchio and Python")
    b.add_argument("model", help=MODEL_HELP)
    b.add_argument("--json")
    b.add_argument("--quick", action="store_true", help="few repetitions (CI)")
    _add_generated(b)
    b.set_defaults(func=cmd_bench)

    ex = sub.add_parser("excite", help="an excitation trajectory for identification (Fourier "
                                       "series, optimised condition number)")
    ex.add_argument("model", help=MODEL_HELP)
    ex.add_argument("-o", "--output", required=True, help="the trajectory CSV to write")
    ex.add_argument("--period", type=_duration, default=10.0, help="s (default 10)")
    ex.add_argument("--periods", type=_positive_int, default=2, help="default 2")
    ex.add_argument("--harmonics", type=_positive_int, default=5, help="default 5")
    ex.add_argument("--iterations", type=_positive_int, default=40,
                    help="optimiser iterations (default 40)")
    ex.add_argument("--seed", type=int, default=0, help="of the random start")
    ex.add_argument("--force", action="store_true", help="replace the output file if it exists")
    ex.set_defaults(func=cmd_excite)

    rc = sub.add_parser("record", help="track a trajectory on a scenario's simulated world and "
                                       "write what a test bench would log")
    rc.add_argument("model", help=MODEL_HELP)
    rc.add_argument("trajectory", help="a CSV written by smcgen excite")
    rc.add_argument("-o", "--output", required=True, help="the data CSV to write")
    rc.add_argument("--case", type=int, help="the scenario case whose world (default: the first)")
    rc.add_argument("--controller", default=None, metavar="LAW",
                    help="a law of the model's set (default its first)")
    rc.add_argument("--force", action="store_true", help="replace the output file if it exists")
    _add_scenario(rc)
    _add_generated(rc)
    rc.set_defaults(func=cmd_record)

    idn = sub.add_parser("identify", help="identify the inertial and friction parameters from "
                                          "recorded data and write a model file")
    idn.add_argument("model", help="the prior: " + MODEL_HELP)
    idn.add_argument("data", help="CSV: t, q_<joint>..., tau_<joint>... (or current_<joint>)")
    idn.add_argument("-o", "--output", required=True, help="the identified model file")
    idn.add_argument("--cutoff", type=_duration, default=10.0,
                     help="Hz, the zero-phase low-pass before differentiation (default 10)")
    idn.add_argument("--torque-constant", metavar="K[,K...]",
                     help="N m per A at the joint, for current_<joint> columns")
    idn.add_argument("--coulomb-smoothing", type=float, default=0.0, metavar="V",
                     help="rad/s: Coulomb friction as tanh(qd/V) (default 0: sign(qd))")
    idn.add_argument("--name", help="the identified robot's name (default <robot>_identified)")
    idn.add_argument("--force", action="store_true", help="replace the output file if it exists")
    idn.add_argument("--json", help="write the base-parameter table here too")
    idn.set_defaults(func=cmd_identify)

    il = sub.add_parser("identify-loop", help="identification closed in simulation: excite, "
                                              "record, identify, regenerate, compare")
    il.add_argument("model", help=MODEL_HELP)
    il.add_argument("--out", metavar="DIR", help="default ./identification/<robot>")
    il.add_argument("--period", type=_duration, default=10.0)
    il.add_argument("--periods", type=_positive_int, default=2)
    il.add_argument("--harmonics", type=_positive_int, default=5)
    il.add_argument("--iterations", type=_positive_int, default=40)
    il.add_argument("--duration", type=_duration,
                    help="seconds of the held-out exercise and Table 3 (default: all)")
    il.add_argument("--json")
    il.set_defaults(func=cmd_identify_loop)

    sc = sub.add_parser("scaling", help="size, compile time and speed of generic chains by "
                                        "joint count, beside Pinocchio")
    sc.add_argument("--dofs", default="3,5,7,9,12", help="joint counts (default 3,5,7,9,12)")
    sc.add_argument("--quick", action="store_true", help="few repetitions")
    sc.add_argument("--no-timing", action="store_true",
                    help="sizes and compile times only: no bench harness (it compiles "
                         "Pinocchio's templates per chain, minutes each)")
    sc.add_argument("--json")
    sc.set_defaults(func=cmd_scaling)

    r = sub.add_parser("run", help="the main job: generate, verify, simulate, summarise")
    r.add_argument("model", nargs="?", default="ets_marse",
                   help="model file or shipped robot (default ets_marse)")
    r.add_argument("--states", type=_positive_int, default=10000)
    r.add_argument("--plot", default="out")
    r.add_argument("--json", default="out/summary.json")
    r.set_defaults(func=cmd_run)

    c = sub.add_parser("cache", help="print (or --clear) the folder of build caches")
    c.add_argument("--clear", action="store_true")
    c.set_defaults(func=cmd_cache)
    return p


def _duration(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a positive, finite duration, got {text}")
    return value


def _spread(text: str) -> float:
    value = _duration(text) if text not in ("0", "0.0") else 0.0
    if value >= 1:
        raise argparse.ArgumentTypeError(f"must be below 1, got {text}")
    return value


def _positive_int(text: str) -> int:
    value = int(text)
    if value <= 0:
        raise argparse.ArgumentTypeError("must be a positive integer")
    return value


def _one_line(text: str) -> str:
    """An error message as one line: control characters a user's name or path may carry (a
    newline) shown escaped, as Python would write them."""
    return re.sub(r"[\x00-\x1f\x7f]", lambda m: repr(m.group())[1:-1], text)


def main(argv: Sequence[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        for option, folder in (("json", False), ("output", False), ("csv", True),
                               ("plot", True), ("work", True)):
            _check_output(getattr(args, option, None), f"--{option}", folder)
        return args.func(args)
    except ModelError as exc:
        print(f"smcgen: error: {_one_line(str(exc))}", file=sys.stderr)
        return 2
    except LawError as exc:  # a law folder of SMCGEN_LAW_PATH that cannot be used
        print(f"smcgen: error: {_one_line(str(exc))}", file=sys.stderr)
        return 2
    except OSError as exc:  # a file the user named could not be read or written
        where = exc.filename or "(file)"
        print(f"smcgen: error: {_one_line(f'{where}: (file): {exc.strerror or exc}')}",
              file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
