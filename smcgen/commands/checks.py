"""What proves the generated code: verify, fuzz, bench, scaling.

Each command's arguments are defined beside its handler."""

from __future__ import annotations

import argparse
from pathlib import Path

from smcgen import paths
from smcgen.bindings.toolchain import TARGETS
from smcgen.derive.errors import ModelError

from . import common


def cmd_verify(args: argparse.Namespace) -> int:
    return verify_model(args.model, states=args.states, json_path=args.json,
                        loop_seconds=args.loop_seconds, generated=common.generated(args))


def verify_model(model_arg: str, states: int = 10000, json_path: str | None = None,
                 loop_seconds: float | None = None, generated: Path | None = None) -> int:
    """`smcgen verify`: every check, the report printed; 1 if any failed."""
    from smcgen.verify.checks import print_report, run_checks

    model = common.load(model_arg)
    with common.progress(f"verifying {model.name}") as step:
        report = run_checks(model, states=states, progress=step, generated=generated,
                            loop_seconds=loop_seconds)
    print_report(report)
    common.write_json(json_path, report.to_json())
    return 0 if report.passed else 1


def cmd_fuzz(args: argparse.Namespace) -> int:
    from smcgen.verify.fuzz import build_fuzzer, run_fuzzer

    model = common.load_controlled(args.model)
    work = Path(args.work) if args.work else paths.cache_part("fuzz") / model.name
    work.mkdir(parents=True, exist_ok=True)
    exe = build_fuzzer(model, work, fast_math=args.fast_math, generated=common.generated(args))
    code, tail = run_fuzzer(exe, args.seconds, work / "corpus")
    print(tail)
    return 0 if code == 0 else 1


def cmd_bench(args: argparse.Namespace) -> int:
    from smcgen.verify.bench import run_bench

    model = common.load_controlled(args.model)
    result = run_bench(model, quick=args.quick, generated=common.generated(args))
    common.write_json(args.json, result)
    return 0


def cmd_scaling(args: argparse.Namespace) -> int:
    from smcgen.verify.scaling import run_scaling

    try:
        dofs = tuple(int(v) for v in args.dofs.split(","))
    except ValueError:
        raise ModelError("--dofs", "(option)", f"'{args.dofs}' is not a list of integers") from None
    from smcgen.derive.model import MAX_JOINTS

    if not dofs or any(not 2 <= d <= MAX_JOINTS for d in dofs):
        raise ModelError("--dofs", "(option)", f"each chain needs 2 to {MAX_JOINTS} joints (the "
                         "most a model may have)")
    rows = run_scaling(dofs, quick=args.quick, timing=not args.no_timing)
    common.write_json(args.json, {"rows": rows})
    return 0


def cmd_datasheet(args: argparse.Namespace) -> int:
    from smcgen.verify import targets
    from smcgen.verify.datasheet import build, markdown

    model = common.load_controlled(args.model)
    if not targets.available():
        raise ModelError(model.path, "controller", "the datasheet needs the Cortex-M toolchain "
                         "and QEMU (run ./setup.sh)")
    with common.progress(f"datasheet of {model.name}"):
        sheet = build(model, common.generated(args), instructions=not args.no_instructions,
                      analysis=not args.no_analysis, libm_rounds=args.libm_rounds)
    print(markdown(sheet), end="")
    common.write_json(args.json, sheet.to_json())
    return 0


def cmd_pil(args: argparse.Namespace) -> int:
    import tempfile

    from smcgen.verify import pil, targets

    model = common.load_controlled(args.model, args)
    law = args.law or model.controller.laws[0]
    if law not in model.controller.laws:
        raise ModelError(model.path, "--law", f"'{law}' is not a law of the model's controller "
                         f"({', '.join(model.controller.laws)})")
    if not targets.available(args.target):
        raise ModelError(model.path, "--target", f"processor-in-the-loop on {args.target} needs "
                         "its cross compiler and QEMU (run ./setup.sh)")
    precision = TARGETS[args.target].precision
    with tempfile.TemporaryDirectory(prefix="smcgen-pil-") as work, \
            common.progress(f"{model.name} on {args.target} in the loop"):
        r = pil.run(model, args.target, precision, Path(work), law, args.duration, args.count,
                    common.generated(args))
    counts = (f"; instructions per period {min(r.instructions)}-{max(r.instructions)} "
              f"(mean {sum(r.instructions) / len(r.instructions):.0f})" if r.instructions else "")
    print(f"{model.name} {law} on {args.target} ({precision}) in the loop: {r.steps} samples, "
          f"statuses {dict(sorted(r.statuses.items()))}, RMS error {r.rms_error_deg:.4f} deg; "
          f"max relative torque difference to the host build {r.max_rel_error:.2e} "
          f"(tolerance {r.tolerance:g}){counts}: {'PASS' if r.passed else 'FAIL'}")
    common.write_json(args.json, {"target": r.target, "precision": r.precision,
                                  "steps": r.steps, "law": law,
                                  "max_rel_error": r.max_rel_error, "tolerance": r.tolerance,
                                  "statuses": {str(k): v for k, v in r.statuses.items()},
                                  "rms_error_deg": r.rms_error_deg,
                                  "instructions": r.instructions, "passed": r.passed})
    return 0 if r.passed else 1


def register(sub: argparse._SubParsersAction) -> None:
    v = sub.add_parser("verify", help="generated C vs Pinocchio and the Python reference")
    v.add_argument("model", help=common.MODEL_HELP)
    v.add_argument("--states", type=common.positive_int, default=10000)
    v.add_argument("--json")
    v.add_argument("--loop-seconds", type=common.duration,
                   help="closed-loop checks over this much of the exercise (default: all)")
    common.add_generated(v)
    v.set_defaults(func=cmd_verify)

    fz = sub.add_parser("fuzz", help="libFuzzer on the generated step and kernels")
    fz.add_argument("model", help=common.MODEL_HELP)
    fz.add_argument("--seconds", type=common.positive_int, default=600)
    fz.add_argument("--work", help="folder for the binary and corpus (default: the cache)")
    fz.add_argument("--fast-math", action="store_true", help="build everything with -Ofast")
    common.add_generated(fz)
    fz.set_defaults(func=cmd_fuzz)

    b = sub.add_parser("bench", help="speed and size, side by side with Pinocchio, the code "
                       "generators CasADi and CppADCodeGen, and Python; exact counts")
    b.add_argument("model", help=common.MODEL_HELP)
    b.add_argument("--json")
    b.add_argument("--quick", action="store_true", help="few repetitions (CI)")
    common.add_generated(b)
    b.set_defaults(func=cmd_bench)

    d = sub.add_parser("datasheet", help="flash, RAM, stack, instructions per step typical "
                       "and worst on each embedded target, Eva and MISRA results")
    d.add_argument("model", help=common.MODEL_HELP)
    d.add_argument("--json", help="also write the figures as JSON")
    d.add_argument("--no-instructions", action="store_true",
                   help="skip the QEMU runs (sizes, RAM and stack only)")
    d.add_argument("--no-analysis", action="store_true", help="skip Frama-C Eva and cppcheck")
    d.add_argument("--libm-rounds", type=common.count, default=0, metavar="N",
                   help="rounds of search for libm's costliest arguments on top of the "
                   "systematic and kept ones (default 0; python -m smcgen.verify.libm_cost "
                   "runs the long search and keeps what it finds)")
    common.add_generated(d)
    d.set_defaults(func=cmd_datasheet)

    pl = sub.add_parser("pil", help="processor-in-the-loop: the controller as firmware under "
                        "QEMU, the plant on the host, against the host build")
    pl.add_argument("model", help=common.MODEL_HELP)
    pl.add_argument("--target", choices=tuple(TARGETS), default="cortex-m7",
                    help="the double build where the target has a double FPU (" + ", ".join(
                        t.name for t in TARGETS.values() if t.double_fpu) + "), else float")
    pl.add_argument("--law", help="a law of the model's controller (default its first)")
    pl.add_argument("--duration", type=common.duration,
                    help="seconds of the exercise (default all of it)")
    pl.add_argument("--count", action="store_true",
                    help="count the target's instructions per period (QEMU logs every "
                    "instruction: slow, keep --duration short)")
    pl.add_argument("--json", help="also write the result as JSON")
    common.add_generated(pl)
    pl.set_defaults(func=cmd_pil)

    sc = sub.add_parser("scaling", help="size, compile time and speed of generic chains by "
                                        "joint count, beside Pinocchio")
    sc.add_argument("--dofs", default="3,5,7,9,12", help="joint counts (default 3,5,7,9,12)")
    sc.add_argument("--quick", action="store_true", help="few repetitions")
    sc.add_argument("--no-timing", action="store_true",
                    help="sizes and compile times only: no bench harness (it compiles "
                         "Pinocchio's templates per chain, minutes each)")
    sc.add_argument("--json")
    sc.set_defaults(func=cmd_scaling)
