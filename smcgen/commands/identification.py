"""Identifying the robot: excite, record, identify, identify-loop.

Each command's arguments are defined beside its handler."""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

from smcgen.derive.errors import ModelError

from . import common


def cmd_excite(args: argparse.Namespace) -> int:
    import numpy as np

    from smcgen.identify.excitation import write_trajectory
    from smcgen.identify.workflow import excite

    model = common.load_controlled(args.model, args)
    common.refuse_existing(args.output, args.force)
    t0 = time.perf_counter()
    with common.progress(f"optimising an excitation for {model.name}"):
        ex = excite(model, harmonics=args.harmonics, period=args.period, periods=args.periods,
                    iterations=args.iterations, seed=args.seed)
    write_trajectory(ex.trajectory, model.controller.sample_time, Path(args.output))
    centre, half, vel = ex.trajectory.bounds()
    print(f"wrote {args.output}: {ex.trajectory.duration:g} s ({args.periods} x {args.period:g} s,"
          f" {args.harmonics} harmonics) at {model.controller.sample_time:g} s, from rest to "
          f"rest at {np.array2string(ex.trajectory.q0, precision=3)} rad")
    print(f"condition number of the scaled base regressor: {ex.condition_start:.4g} (random "
          f"start) -> {ex.condition:.4g} in {time.perf_counter() - t0:.1f} s")
    if ex.weak:  # identify holds what this motion barely sees at the prior: say which
        from smcgen.identify.estimate import WELL_CONDITIONED

        print(f"above {WELL_CONDITIONED:g}: identify will hold the directions this motion "
              f"barely excites near the prior; the weakest is made of {ex.weak} (more "
              "--harmonics, --iterations or a longer --period may excite it; a joint whose "
              "limits or drive leave it no room to move cannot be)")
    for j, c, h, v in zip(model.joints, centre, half, vel, strict=True):
        print(f"  {j.name:>22}: {c - h:+.3f} .. {c + h:+.3f} (limits {j.q_min:+.3f} .. "
              f"{j.q_max:+.3f}), |qd| <= {v:.3f} of {j.qd_max:g}")
    return 0


def cmd_record(args: argparse.Namespace) -> int:
    import numpy as np

    from smcgen.identify.excitation import read_trajectory
    from smcgen.identify.record import SERVO, record, write_recording

    law = args.controller
    if args.generated and not law:  # the servo is generated here: the folder would be unread
        raise ModelError("--generated", "(option)", "names the folder of --controller's law; "
                         "without --controller, record generates the bench's servo itself")
    model = common.load_controlled(args.model)
    common.refuse_existing(args.output, args.force)
    traj = read_trajectory(args.trajectory, model)
    run, world = record(model, traj, case=args.case, law=law,
                        generated=common.generated(args) if law else None,
                        scenario=args.scenario)
    write_recording(run, model, Path(args.output))
    m = run.metrics()
    by = law or f"the bench's servo ({SERVO} on the prior)"
    print(f"wrote {args.output}: {run.t.size} samples of case {world.subject}'s world tracked by "
          f"{by} (RMS error {m['rms_error_deg']:.3f} deg, peak |tau| "
          f"{np.abs(run.tau).max():.2f} N m)")
    return 0


def cmd_identify(args: argparse.Namespace) -> int:
    from smcgen.identify.model_file import write_identified
    from smcgen.identify.report import print_identification
    from smcgen.identify.workflow import identify_file, parse_torque_constant

    model = common.load(args.model)
    common.refuse_existing(args.output, args.force)
    if not (math.isfinite(args.coulomb_smoothing) and args.coulomb_smoothing >= 0):
        raise ModelError("--coulomb-smoothing", "(option)", "must be a finite velocity >= 0")
    name = args.name or f"{model.name}_identified"
    from smcgen.derive.names import robot_name_problem

    problem = robot_name_problem(name)
    if problem:
        raise ModelError("--name", "(option)", problem)
    with common.progress(f"identifying {model.name}"):
        ident = identify_file(model, args.data, cutoff_hz=args.cutoff,
                              torque_constant=parse_torque_constant(args.torque_constant, model),
                              smoothing=args.coulomb_smoothing)
    out = write_identified(model, ident.estimate, args.data, Path(args.output), name)
    print_identification(ident)
    for kind, text in ident.doubts():  # consistent, and perhaps meaningless: say so
        print(f"smcgen: {kind}: {args.data}: {text}", file=sys.stderr)
    print(f"wrote {args.output} (robot '{out.name}'): regenerate with 'smcgen generate "
          f"{args.output}'")
    if args.json:
        from smcgen.identify.workflow import base_table

        common.write_json(args.json, {"condition": ident.estimate.condition,
                                "rows": ident.estimate.rows,
                                "base": base_table(ident)})
    return 0


def cmd_identify_loop(args: argparse.Namespace) -> int:
    from smcgen.identify.study import print_study, run_study

    model = common.load_controlled(args.model, args)
    out = Path(args.out) if args.out else Path.cwd() / "identification" / model.name
    with common.progress(f"identification study of {model.name}") as step:
        study = run_study(model, out, harmonics=args.harmonics, period=args.period,
                          periods=args.periods, iterations=args.iterations,
                          duration=args.duration, progress=step)
    print_study(study)
    common.write_json(str(out / "study.json"), study.to_json())
    common.write_json(args.json, study.to_json())
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    ex = sub.add_parser("excite", help="an excitation trajectory for identification (Fourier "
                                       "series, optimised condition number)")
    ex.add_argument("model", help=common.MODEL_HELP)
    ex.add_argument("-o", "--output", required=True, help="the trajectory CSV to write")
    ex.add_argument("--period", type=common.duration, default=10.0, help="s (default 10)")
    ex.add_argument("--periods", type=common.positive_int, default=2, help="default 2")
    ex.add_argument("--harmonics", type=common.positive_int, default=5, help="default 5")
    ex.add_argument("--iterations", type=common.positive_int, default=40,
                    help="optimiser iterations (default 40)")
    ex.add_argument("--seed", type=int, default=0, help="of the random start")
    ex.add_argument("--force", action="store_true", help="replace the output file if it exists")
    ex.set_defaults(func=cmd_excite, pinned=True)  # smcgen/pinned.py

    rc = sub.add_parser("record", help="track a trajectory on a scenario's simulated world and "
                                       "write what a test bench would log")
    rc.add_argument("model", help=common.MODEL_HELP)
    rc.add_argument("trajectory", help="a CSV written by smcgen excite")
    rc.add_argument("-o", "--output", required=True, help="the data CSV to write")
    rc.add_argument("--case", type=int, help="the scenario case whose world (default: the first)")
    rc.add_argument("--controller", default=None, metavar="LAW",
                    help="a law of the model's generated set (default: the bench's "
                         "servo, computed torque on the prior, each joint as stiff as its "
                         "friction needs)")
    rc.add_argument("--force", action="store_true", help="replace the output file if it exists")
    common.add_scenario(rc)
    common.add_generated(rc)
    rc.set_defaults(func=cmd_record, pinned=True)  # smcgen/pinned.py

    idn = sub.add_parser("identify", help="identify the inertial and friction parameters from "
                                          "recorded data and write a model file")
    idn.add_argument("model", help="the prior: " + common.MODEL_HELP)
    idn.add_argument("data", help="CSV: t, q_<joint>..., tau_<joint>... (or current_<joint>)")
    idn.add_argument("-o", "--output", required=True, help="the identified model file")
    idn.add_argument("--cutoff", type=common.duration, default=10.0,
                     help="Hz, the zero-phase low-pass before differentiation (default 10)")
    idn.add_argument("--torque-constant", metavar="K[,K...]",
                     help="N m per A at the joint, for current_<joint> columns")
    idn.add_argument("--coulomb-smoothing", type=float, default=0.0, metavar="V",
                     help="rad/s: Coulomb friction as tanh(qd/V) (default 0: sign(qd))")
    idn.add_argument("--name", help="the identified robot's name (default <robot>_identified)")
    idn.add_argument("--force", action="store_true", help="replace the output file if it exists")
    idn.add_argument("--json", help="write the base-parameter table here too")
    idn.set_defaults(func=cmd_identify, pinned=True)  # smcgen/pinned.py

    il = sub.add_parser("identify-loop", help="identification closed in simulation: excite, "
                                              "record, identify, regenerate, compare")
    il.add_argument("model", help=common.MODEL_HELP)
    il.add_argument("--out", metavar="DIR", help="default ./identification/<robot>")
    il.add_argument("--period", type=common.duration, default=10.0)
    il.add_argument("--periods", type=common.positive_int, default=2)
    il.add_argument("--harmonics", type=common.positive_int, default=5)
    il.add_argument("--iterations", type=common.positive_int, default=40)
    il.add_argument("--duration", type=common.duration,
                    help="seconds of the held-out exercise and Table 3 (default: all)")
    il.add_argument("--json")
    il.set_defaults(func=cmd_identify_loop, pinned=True)  # smcgen/pinned.py
