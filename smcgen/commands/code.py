"""Model files in and out, and the generated code: generate, import, urdf, mjcf.

Each command's arguments are defined beside its handler."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from smcgen import paths
from smcgen.api import check_laws
from smcgen.derive.errors import ModelError
from smcgen.fileio.atomic import replace_file

from . import common


def cmd_generate(args: argparse.Namespace) -> int:
    return generate_model(args.model, out=args.out, check=args.check, kernels=args.kernels)


def generate_model(model_arg: str, out: str | None = None, check: bool = False,
                   kernels: str = "all") -> int:
    """`smcgen generate`: write (or with `check`, compare) the model's folder."""
    from smcgen.codegen.generate import generate
    from smcgen.fileio.folder import edited_files, stale_diff, write

    model = common.load(model_arg)
    folder = Path(out) if out else paths.default_generated(model.name)
    t0 = time.perf_counter()
    with common.progress(f"generating {model.name}") as step:
        gen = generate(model, progress=step, kernels=kernels)
    elapsed = time.perf_counter() - t0
    if check:
        diff = stale_diff(gen.files, folder)
        if diff:
            sys.stdout.write(diff)
            again = " ".join([f"smcgen generate {model_arg}", *([f"--out {out}"] if out else []),
                              *([f"--kernels {kernels}"] if kernels != "all" else [])])
            edited = edited_files(folder, gen.files)
            if edited:  # generate would refuse to replace them: say so, not only "run it"
                more = f" (and {len(edited) - 1} more)" if len(edited) > 1 else ""
                print(f"smcgen: {folder} is stale for {model_arg}, and {edited[0]}{more} was "
                      "edited by hand since smcgen wrote it: move it away or restore it, then "
                      f"run '{again}'", file=sys.stderr)
            else:
                print(f"smcgen: {folder} is stale for {model_arg}: run '{again}'",
                      file=sys.stderr)
            return 1
        print(f"{folder}: up to date with {model_arg}")
        return 0
    check_laws(model, gen)
    write(gen.files, folder, model.name)
    flops = gen.flops("ctrl_dyn") if any(k.name == "ctrl_dyn" for k in gen.kernels) else 0
    print(f"wrote {len(gen.files)} files, {gen.total_bytes / 1024:.1f} KiB, to {folder} "
          f"in {elapsed:.2f} s; controller dynamics (M0, df/dt): {flops} flops")
    if model.snapped:
        print(f"{len(model.snapped)} angle(s) within {model.snap_tolerance:g} rad of a multiple of "
              "pi/2 taken as "
              f"exact: {', '.join(model.snapped)}")
    return 0


def cmd_urdf(args: argparse.Namespace) -> int:
    from smcgen.derive.urdf import to_urdf

    model = common.load(args.model)
    common.refuse_existing(args.output, args.force)
    replace_file(Path(args.output), to_urdf(model))
    print(f"wrote {args.output}")
    return 0


def cmd_mjcf(args: argparse.Namespace) -> int:
    from smcgen.simulate.mujoco_plant import model_mjcf, world_mjcf

    model = common.load(args.model)
    common.refuse_existing(args.output, args.force)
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


def cmd_fmu(args: argparse.Namespace) -> int:
    from smcgen.fmu.package import build_controller, build_plant

    model = common.load_controlled(args.model)
    suffix = "_float" if args.precision == "float" and args.unit == "controller" else ""
    out = Path(args.output or f"{model.name}_{args.unit}{suffix}.fmu")
    common.check_output(str(out), "-o", folder=False)
    common.refuse_existing(str(out), args.force)
    if args.unit == "plant" and (args.precision != "double" or args.measured_velocity):
        raise ModelError(str(out), "--unit", "--precision and --measured-velocity are the "
                         "controller's: the plant FMU simulates in double")
    if args.unit == "controller" and (args.actuators or args.case is not None):
        raise ModelError(str(out), "--unit", "--actuators and --case are the plant's")
    with common.progress(f"FMI {args.fmi} {args.unit} FMU of {model.name}"):
        if args.unit == "controller":
            fmu = build_controller(model, out, args.fmi, args.precision, args.measured_velocity,
                                   common.generated(args))
        else:
            fmu = build_plant(model, out, args.fmi, args.case, common.generated(args),
                              args.actuators)
    print(f"wrote {out}: FMI {args.fmi}.0 co-simulation, {fmu.identifier}, "
          f"{len(fmu.variables)} variables, communication step {fmu.step:g} s")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    g = sub.add_parser("generate", help="write generated/<robot>/ from a model file")
    g.add_argument("model", help=common.MODEL_HELP)
    g.add_argument("--out", help="output folder (default generated/<robot>)")
    g.add_argument("--check", action="store_true", help="compare only; diff and exit 1 if stale")
    g.add_argument("--kernels", default="all", metavar="PROFILE",
                   help="all (default: every kernel, what verify and the analysis tools use), "
                        "controller (only what the controller calls: G0, ctrl_dyn; for "
                        "firmware), or a comma-separated list of kernels (the controller's are "
                        "always added)")
    g.set_defaults(func=cmd_generate)

    u = sub.add_parser("urdf", help="export the model as URDF")
    u.add_argument("model", help=common.MODEL_HELP)
    u.add_argument("-o", "--output", required=True)
    u.add_argument("--force", action="store_true", help="replace the output file if it exists")
    u.set_defaults(func=cmd_urdf)

    mj = sub.add_parser("mjcf", help="export the model (or a scenario case's true world) as "
                                     "MuJoCo MJCF")
    mj.add_argument("model", help=common.MODEL_HELP)
    mj.add_argument("-o", "--output", required=True)
    mj.add_argument("--force", action="store_true", help="replace the output file if it exists")
    mj.add_argument("--case", type=int, help="the true world of this scenario case instead of "
                                             "the model")
    common.add_scenario(mj)
    mj.set_defaults(func=cmd_mjcf)

    fm = sub.add_parser("fmu", help="the generated controller, or the simulated plant, as a "
                                    "co-simulation FMU (FMI 3.0 or 2.0)")
    fm.add_argument("model", help=common.MODEL_HELP)
    fm.add_argument("--unit", choices=("controller", "plant"), default="controller",
                    help="controller (default): the generated C behind FMI; plant: the "
                         "scenario's world as smcgen simulates it (rigid drives)")
    fm.add_argument("--fmi", type=int, choices=(3, 2), default=3, help="the standard's "
                                                                      "version (default 3)")
    fm.add_argument("--precision", choices=("double", "float"), default="double",
                    help="the controller's build (the FMU's variables are doubles either way)")
    fm.add_argument("--measured-velocity", action="store_true",
                    help="the controller reads the qd inputs (default: it estimates velocity)")
    fm.add_argument("--case", type=int, help="the plant of this scenario case (default the "
                                             "first)")
    fm.add_argument("--actuators", action="store_true",
                    help="the plant with the scenario's drives ([actuators]: springs, current "
                         "loop, ripple, delay, encoder side), at the step simulate --actuators "
                         "chooses")
    fm.add_argument("-o", "--output", "--out", help="the .fmu to write (default "
                                                    "<robot>_<unit>.fmu)")
    fm.add_argument("--force", action="store_true", help="replace the output file if it exists")
    common.add_generated(fm)
    fm.set_defaults(func=cmd_fmu)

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
    im.add_argument("--effort", type=common.duration, metavar="LIMIT",
                    help="N m (N): the drive limit of every joint whose URDF has none (no "
                         "<limit>, or effort=\"0\" as ROS-Industrial writes)")
    im.add_argument("--velocity", type=common.duration, metavar="LIMIT",
                    help="rad/s (m/s): the same for velocity limits")
    im.add_argument("--force", action="store_true", help="replace the output file if it exists")
    im.set_defaults(func=cmd_import)
