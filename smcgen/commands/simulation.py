"""The closed loop: simulate (Table 3), faults, teach, campaign.

Each command's arguments are defined beside its handler."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from . import common


def cmd_simulate(args: argparse.Namespace) -> int:
    if args.start_offset:
        return simulate_start_offset(args)
    return simulate_model(args.model, subject=args.subject, controller=args.controller,
                          backend=args.backend, plant=common.plant(args),
                          duration=args.duration, plot=args.plot, csv=args.csv,
                          json_path=args.json, scenario=args.scenario,
                          controller_model=args.controller_model,
                          generated=common.generated(args), sizes=args,
                          actuators=args.actuators)


def simulate_model(model_arg: str, subject: str = "all", controller: str = "all",
                   backend: str = "c", plant: str = "c", duration: float | None = None,
                   plot: str | None = None, csv: str | None = None,
                   json_path: str | None = None, scenario: str | None = None,
                   controller_model: str | None = None, generated: Path | None = None,
                   sizes: argparse.Namespace | None = None, actuators: bool = False) -> int:
    """`smcgen simulate`: the comparison of a set of laws, its table printed."""
    from smcgen.simulate.comparison import failures, print_table, run_comparison
    from smcgen.simulate.scenario import load_scenario

    model = common.load_controlled(model_arg, sizes)
    found = load_scenario(model, scenario)
    if actuators:
        found = found.actuated()
        print(f"world with the scenario's drives: {', '.join(found.world.actuators.elements)}")
    ctrl = common.load_controlled(controller_model) if controller_model else None
    with common.progress(f"simulating {model.name}") as step:
        result = run_comparison(model, subjects=subject, controllers=controller,
                                backend=backend, duration=duration, plot_dir=plot,
                                csv_dir=csv, progress=step, generated=generated, plant=plant,
                                scenario=found, controller_model=ctrl)
    print_table(result)
    common.write_json(json_path, result.to_json())
    lost = failures(result)
    for line in lost:
        print(f"smcgen simulate: {line}", file=sys.stderr)
    return 1 if lost else 0


def simulate_start_offset(args: argparse.Namespace) -> int:
    """`smcgen simulate --start-offset N`: drawn starts away from the reference; exit 1 if an
    arm travelled away from it."""
    from smcgen.simulate import start_offset
    from smcgen.simulate.comparison import choose_laws
    from smcgen.simulate.scenario import load_scenario

    model = common.load_controlled(args.model, args)
    laws = tuple(choose_laws(model, args.controller))
    with common.progress("starting away from the reference"):
        rows = start_offset.run_cases(model, laws, args.start_offset,
                                      generated=common.generated(args),
                                      scenario=load_scenario(model, args.scenario))
    start_offset.print_cases(rows)
    common.write_json(args.json, {"model": model.name, "start_offset": rows})
    return 0 if all(r["moved_away_deg"] < start_offset.MOVED_AWAY_LIMIT_DEG for r in rows) else 1


def cmd_actuators(args: argparse.Namespace) -> int:
    from smcgen.simulate.actuated import QUICK, VARIANTS, print_rows, run_variants
    from smcgen.simulate.c_plant import CLoop
    from smcgen.simulate.scenario import load_scenario

    model = common.load_controlled(args.model, args)
    scenario = load_scenario(model, args.scenario)
    scenario.actuated()  # a clear error if the scenario describes no drives
    names = {"all": None, "quick": QUICK}.get(args.variants)
    if args.variants not in ("all", "quick"):
        names = tuple(x.strip() for x in args.variants.split(";") if x.strip())
        known = [v.name for v in VARIANTS]
        unknown = [x for x in names if x not in known]
        if unknown or not names:
            from smcgen.derive.errors import ModelError

            raise ModelError(args.model, "--variants", f"'{', '.join(unknown) or args.variants}'"
                             f" is not a variant (all, quick, or of: {'; '.join(known)})")
    with common.progress("driving the worlds") as step:
        rows = run_variants(model, scenario, names, duration=args.duration,
                            loop=CLoop(model, common.generated(args)), progress=step)
    print_rows(rows, scenario)
    common.write_json(args.json, {"model": model.name, "rows": [r.to_json() for r in rows]})
    return 0


def cmd_faults(args: argparse.Namespace) -> int:
    from smcgen.simulate.faults import print_faults, run_faults
    from smcgen.simulate.scenario import load_scenario

    model = common.load_controlled(args.model)
    scenario = load_scenario(model, args.scenario)
    with common.progress("injecting faults"):
        outcomes = run_faults(model, law=args.controller or model.controller.laws[0],
                              generated=common.generated(args),
                              scenario=scenario)
    print_faults(outcomes)
    common.write_json(args.json, {"scenarios": [{"name": o.scenario.name,
                                           "description": o.scenario.description,
                                           "passed": o.passed, "failures": o.failures,
                                           **o.figures} for o in outcomes]})
    return 0 if all(o.passed for o in outcomes) else 1


def cmd_teach(args: argparse.Namespace) -> int:
    from smcgen.simulate.scenario import load_scenario
    from smcgen.simulate.teach import print_teach, run_teach

    model = common.load_controlled(args.model, args)
    scenario = load_scenario(model, args.scenario)
    with common.progress("the therapist moves the arm"):
        outcomes = run_teach(model, scenario, generated=common.generated(args),
                             duration=args.duration)
    assert scenario.teach is not None
    print_teach(outcomes, scenario.teach)
    common.write_json(args.json, {"teach": [o.as_dict() for o in outcomes]})
    return 0 if all(o.refused == 0 for o in outcomes) else 1


def cmd_campaign(args: argparse.Namespace) -> int:
    from smcgen.simulate.cluster import interrupt_held

    t0 = time.perf_counter()
    try:
        with interrupt_held():  # a Ctrl-C during the imports is not a library's to swallow
            from smcgen.simulate.campaign import Options, print_summary, run_campaign, summarise
            from smcgen.simulate.comparison import choose_laws
            from smcgen.simulate.scenario import load_scenario

            model = common.load_controlled(args.model, args)
            options = Options(seed=args.seed, duration=args.duration,
                              gain_spread=args.gain_spread, substeps=args.substeps,
                              laws=tuple(choose_laws(model, args.controller)),
                              actuators=args.actuators, start_offset=args.start_offset)
            if args.actuators:
                load_scenario(model, args.scenario).actuated()  # a clear error without drives
    except KeyboardInterrupt:
        print("smcgen campaign: interrupted before any run started", file=sys.stderr)
        return 130
    out = Path(args.out) if args.out else Path.cwd() / "campaign" / model.name
    try:
        rows = run_campaign(model, args.runs, out, options, scheduler=args.scheduler,
                            workers=args.workers, generated=common.generated(args),
                            worker_wait=args.worker_wait,
                            scenario_file=args.scenario, progress=not args.no_progress)
    except KeyboardInterrupt:
        print(f"smcgen campaign: interrupted; the finished runs are kept in {out}: the same "
              "command resumes", file=sys.stderr)
        return 130
    summary = summarise(rows, load_scenario(model, args.scenario))
    print_summary(summary, time.perf_counter() - t0)
    print(f"rows, summary and plots in {out}")
    common.write_json(args.json, summary)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    s = sub.add_parser("simulate", help="closed-loop comparison of Table 3 and Fig. 3")
    s.add_argument("model", help=common.MODEL_HELP)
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
    common.add_scenario(s)
    s.add_argument("--controller-model", metavar="FILE",
                   help="run the controllers generated from this model (same joints, e.g. one "
                        "written by smcgen identify; its code from --generated, default "
                        "generated/<its robot>) in MODEL's worlds")
    s.add_argument("--duration", type=common.duration, help="seconds (default: the whole exercise)")
    s.add_argument("--json")
    s.add_argument("--start-offset", type=common.positive_int, metavar="N",
                   help="instead of the exercise: N drawn starts away from the reference "
                        "(docs/simulation.md)")
    s.add_argument("--plot", help="folder for the Fig. 3 PNGs")
    s.add_argument("--csv", help="folder for one CSV per run")
    s.add_argument("--actuators", action="store_true",
                   help="in a world with the scenario's drives ([actuators]: elasticity, "
                        "encoder side, current loop, ripple, delay) instead of ideal ones")
    common.add_generated(s)
    s.set_defaults(func=cmd_simulate)

    ac = sub.add_parser("actuators", help="Table 3 under the scenario's drives, element by "
                                          "element, and a sweep beyond them")
    ac.add_argument("model", help=common.MODEL_HELP)
    common.add_scenario(ac)
    ac.add_argument("--variants", default="all",
                    help="all (default), quick (rigid, elastic with the motor encoder, all "
                         "drives) or a semicolon-separated list of the variants' names")
    ac.add_argument("--duration", type=common.duration,
                    help="seconds per run (default: the whole exercise)")
    ac.add_argument("--json")
    common.add_generated(ac)
    ac.set_defaults(func=cmd_actuators)

    fa = sub.add_parser("faults", help="fault injection in the closed loop (the scenario's "
                                       "[faults])")
    fa.add_argument("model", help=common.MODEL_HELP)
    common.add_scenario(fa)
    fa.add_argument("--controller", default=None, metavar="LAW",
                    help="a law of the model's set (default its first)")
    fa.add_argument("--json")
    common.add_generated(fa)
    fa.set_defaults(func=cmd_faults)

    te = sub.add_parser("teach", help="the teach scenario: the interaction force a therapist "
                                      "feels with the teach law, a passive robot, a stiff hold")
    te.add_argument("model", help=common.MODEL_HELP)
    common.add_scenario(te)
    te.add_argument("--duration", type=common.duration,
                    help="seconds (default: the whole exercise)")
    te.add_argument("--json")
    common.add_generated(te)
    te.set_defaults(func=cmd_teach)

    ca = sub.add_parser("campaign", help="Monte Carlo campaign of drawn worlds on Dask "
                                         "(resumable)")
    ca.add_argument("model", help=common.MODEL_HELP)
    ca.add_argument("--runs", type=common.positive_int, default=100, help="draws (default 100)")
    ca.add_argument("--scheduler", metavar="ADDRESS",
                    help="a running Dask scheduler (tcp://host:8786); default: a LocalCluster")
    ca.add_argument("--workers", type=common.positive_int, default=2,
                    help="LocalCluster worker processes (default 2)")
    ca.add_argument("--worker-wait", type=common.duration, default=60.0, metavar="S",
                    help="with --scheduler: seconds to wait for a first worker (default 60)")
    ca.add_argument("--out", metavar="DIR", help="default ./campaign/<robot>")
    ca.add_argument("--seed", type=int, default=1)
    ca.add_argument("--controller", default="both", metavar="LAWS",
                    help="the laws each draw runs: both (default: the paper's two), all (every "
                    "tracking law of the model's set), a law, or a comma-separated list")
    ca.add_argument("--duration", type=common.duration, help="seconds per run (default: the whole "
                                                       "exercise)")
    ca.add_argument("--gain-spread", type=common.spread, default=0.0,
                    help="also draw phi, lambda, k within +- this fraction (default 0)")
    ca.add_argument("--substeps", type=common.positive_int,
                    help="RK4 steps per sample (default: the fewest that keep the integration "
                         "error per sample below 1e-3 encoder counts, chosen and printed)")
    ca.add_argument("--actuators", action="store_true",
                    help="worlds with the scenario's drives, their springs, current-loop "
                         "bandwidth and delay drawn too ([campaign] stiffness, bandwidth, delay)")
    common.add_scenario(ca)
    ca.add_argument("--start-offset", action="store_true",
                    help="each draw also runs from a start away from the reference")
    ca.add_argument("--no-progress", action="store_true", help="no progress bar")
    ca.add_argument("--json", help="write the summary here too")
    common.add_generated(ca)
    ca.set_defaults(func=cmd_campaign)
