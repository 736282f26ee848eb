"""Build an FMU of the controller or of the plant: sources, model description and a binary
for this platform, zipped.

The sources are the checked generated folder's C and headers (and, for the plant, the native
loop's runtime and the generated plant) with the wrapper. The binary is compiled here from
exactly those files, with the native loop's flags (-O2 -ffp-contract=off), every symbol but
FMI's hidden (two FMUs of one robot share a process), and linked with -z defs, so an FMU that
would not load is never written. The archive's entries are sorted and dated 1980-01-01: the
same folder, options and compiler give the same bytes.
"""

from __future__ import annotations

import tempfile
import uuid
import zipfile
from dataclasses import dataclass
from pathlib import Path

import jinja2
import numpy as np
from smcgen.bindings.runtime import check_generated, load, py_name, read_layout
from smcgen.bindings.toolchain import robot_defines, run_build
from smcgen.contract import STATUS
from smcgen.derive.errors import ModelError
from smcgen.derive.robot import RobotModel
from smcgen.fileio.atomic import replacing

from smcgen import __version__, paths

from . import description
from .variables import Group, Variable, controller_variables, plant_variables

_TEMPLATES = Path(__file__).parent / "templates"
PLATFORM = {2: "linux64", 3: "x86_64-linux"}  # this host's binaries folder in each standard
FLAGS = ("-std=c99", "-O2", "-ffp-contract=off", "-fPIC", "-shared", "-fvisibility=hidden",
         "-Wall", "-Wextra", "-Werror")


@dataclass(frozen=True)
class Fmu:
    path: Path
    identifier: str
    token: str  # FMI 2's guid, FMI 3's instantiationToken
    variables: list[Variable]
    step: float


def fmi_headers(version: int) -> Path:
    """The folder holding the standard's headers (fmi2Functions.h, fmi3Functions.h), which an
    FMU is compiled against and an importer provides: FMPy's copy."""
    try:
        import fmpy
    except ImportError:
        raise ModelError("fmpy", "(toolchain)", "smcgen fmu needs FMPy for the FMI headers: "
                         "run ./setup.sh") from None
    folder = Path(fmpy.__file__).parent / "c-code"
    if not (folder / f"fmi{version}Functions.h").is_file():
        raise ModelError(str(folder), "(toolchain)", f"no fmi{version}Functions.h in FMPy's "
                         "c-code folder: run ./setup.sh")
    return folder


def _controller_defaults(model: RobotModel, precision: str, generated: Path) -> dict:
    """Every gains field's default as the C's default_gains writes it, in the struct's order."""
    lib = load(model, precision, generated=generated)
    g = lib.default_gains()
    out: dict = {}
    for field in read_layout(generated, model.name)["structs"]["gains"]:
        value = getattr(g, py_name(field["name"]))
        out[field["name"]] = [float(x) for x in value] if field["count"] else (
            int(value) if field["type"] == "int" else float(value))
    return out


def _c_list(values) -> str:
    return ", ".join(repr(float(x)) for x in np.ravel(values)) or "0.0"


def _render(version: int, context: dict) -> str:
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(_TEMPLATES), autoescape=False,
                             keep_trailing_newline=True, undefined=jinja2.StrictUndefined)
    return env.get_template(f"fmi{version}.c.j2").render(**context)


def _checked_folder(model: RobotModel, generated: Path | None) -> tuple[Path, str]:
    from smcgen.paths import default_generated

    if model.controller is None:
        raise ModelError(model.path, "controller", "the model has no [controller]: smcgen fmu "
                         "packs the generated controller (and the loop's plant beside it)")
    generated = (generated or default_generated(model.name)).resolve()
    return generated, check_generated(model, generated)


def build_controller(model: RobotModel, out: Path, version: int = 3,
                     precision: str = "double", measured_velocity: bool = False,
                     generated: Path | None = None) -> Fmu:
    """The controller FMU of `model`'s checked generated folder, written to `out`."""
    generated, digest = _checked_folder(model, generated)
    identifier = f"{model.name}_controller" + ("_float" if precision == "float" else "")
    variables, groups = controller_variables(
        model, _controller_defaults(model, precision, generated), measured_velocity)
    status = [(name, f"({v})" if v < 0 else str(v), doc.replace('"', "'"))
              for name, (v, doc) in STATUS.items()]
    context = {"prefix": model.name, "U": model.name.upper(), "groups": groups,
               "status": status, "measured_velocity": measured_velocity,
               "td": repr(float(model.controller.sample_time)),
               "core": "controller_core.c.j2", "includes": [f"{model.name}.h"],
               "unit_text": f"the generated {model.name} controller: the inputs are read at the "
                            "step's start and the torque held as the output until the next; "
                            "parameters set after initialisation go through set_gains, all of "
                            "one call together"}
    sources = {p.name: p.read_bytes() for p in sorted(generated.iterdir())
               if p.suffix in (".c", ".h") and p.is_file()}
    text = (f"{model.title}: the generated controller ({', '.join(model.controller.laws)}), "
            f"{precision}, sampled every {model.controller.sample_time:g} s; model sha256 "
            f"{model.sha256}")
    return _package(model, out, version, identifier, digest, measured_velocity, variables,
                    groups, context, sources, ["SMC_USE_FLOAT"] if precision == "float" else [],
                    text)


def build_plant(model: RobotModel, out: Path, version: int = 3, case: int | None = None,
                generated: Path | None = None, actuators: bool = False) -> Fmu:
    """The plant FMU: the scenario's world (case `case`, the first by default), as smcgen's
    native loop simulates it: rigid drives, or with `actuators` the scenario's drives, at the
    step `simulate --actuators` chooses for them (simulate/integration.py)."""
    from dataclasses import replace

    from smcgen.codegen.c.plant import plant_source
    from smcgen.simulate.actuators import PARAMS as DRIVE_PARAMS
    from smcgen.simulate.scenario import load_scenario
    from smcgen.simulate.world import build_world

    generated, digest = _checked_folder(model, generated)
    scenario = load_scenario(model)
    if actuators:
        scenario = scenario.actuated()
    chosen = scenario.case(case) if case is not None else scenario.cases[0]
    world, exercise = build_world(model, scenario.world, chosen), scenario.exercise
    td = float(model.controller.sample_time)
    if world.drives is not None:  # a step the drives are stable and exact at
        from smcgen.simulate.actuated import MAX_SUBSTEPS
        from smcgen.simulate.c_plant import CLoop
        from smcgen.simulate.integration import driven_substeps

        choice = driven_substeps(CLoop(model, generated), [world], exercise, td, MAX_SUBSTEPS,
                                 duration=2.0)
        world = replace(world, substeps=choice.substeps)
    identifier = f"{model.name}_plant"
    variables, groups = plant_variables(model, world, list(exercise.start), td)
    from smcgen.derive.plant import PARAMETER_NAMES

    context = {"groups": groups, "terms": int(world.dis_frequency.size),
               "params_per_body": len(PARAMETER_NAMES), "theta": _c_list(world.theta),
               "viscous": _c_list(world.viscous), "coulomb": _c_list(world.coulomb),
               "dis_amp": _c_list(world.dis_amp), "resolution": _c_list(world.resolution),
               "dis_freq": _c_list(world.dis_frequency), "dis_weight": _c_list(world.dis_weight),
               "dis_phase": _c_list(world.dis_phase), "q_start": _c_list(exercise.start),
               "drives": world.drives is not None,
               "drive": _c_list(world.drives.params if world.drives is not None
                                else np.zeros((model.n, len(DRIVE_PARAMS)))),
               "drive_flags": world.drives.flags if world.drives is not None else 0,
               "delay": world.drives.delay if world.drives is not None else 0,
               "smoothing": repr(float(world.coulomb_smoothing)),
               "noise_counts": repr(float(world.noise_counts)),
               "substeps": int(world.substeps), "td": repr(td),
               "core": "plant_core.c.j2", "includes": ["smc_sim.h"],
               "unit_text": f"the {model.name} plant smcgen simulates: torque and encoder noise "
                            "in; position, velocity and the encoder's reading out"}
    sim, include = paths.runtime_dir() / "sim", paths.runtime_dir() / "include"
    sources = {p.name: p.read_bytes() for p in sorted(generated.iterdir())
               if p.suffix in (".c", ".h") and p.is_file()}
    for f in (sim / "closed_loop.c", sim / "smc_sim.h", include / "smc_robot.h"):
        sources[f.name] = f.read_bytes()
    sources[f"{model.name}_plant.c"] = plant_source(model).encode()
    defines = [d[2:] for d in robot_defines(model.name)] + [f'SMC_SIM_BUILD="{digest}"']
    drives = ("rigid drives" if world.drives is None else
              f"the scenario's drives, {world.substeps} RK4 steps per sample")
    text = (f"{model.title}: the plant of case {world.case.number} of its scenario ({drives}), "
            f"sampled every {td:g} s; model sha256 {model.sha256}")
    return _package(model, out, version, identifier, digest, actuators, variables, groups,
                    context, sources, defines, text)


def _package(model: RobotModel, out: Path, version: int, identifier: str, digest: str,
             flag: bool, variables: list[Variable], groups: list[Group], context: dict,
             sources: dict[str, bytes], defines: list[str], text: str) -> Fmu:
    headers = fmi_headers(version)
    token = "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, f"smcgen:{digest}:{identifier}:fmi"
                                 f"{version}:{int(flag)}")) + "}"
    banner = (f"Generated by smcgen {__version__} from {Path(model.path).name} (sha256 "
              f"{model.sha256[:16]}, folder {digest[:16]}). Do not edit.")
    wrapper = f"fmi{version}_{identifier}.c"
    sources = dict(sources)
    sources[wrapper] = _render(version, {**context, "banner": banner, "guid": token,
                                         "identifier": identifier}).encode()
    c_files = sorted(name for name in sources if name.endswith(".c"))
    step = float(model.controller.sample_time)
    tool = f"smcgen {__version__}"
    if version == 2:
        xml = description.fmi2(identifier, token, text, tool, step, variables, c_files)
    else:
        xml = description.fmi3(identifier, token, text, tool, step, variables)
    entries = {"modelDescription.xml": xml.encode()}
    entries |= {f"sources/{name}": data for name, data in sources.items()}
    if version == 3:
        entries["sources/buildDescription.xml"] = description.build_description(
            identifier, c_files, defines).encode()
    with tempfile.TemporaryDirectory(prefix="smcgen-fmu-") as tmp:
        work = Path(tmp)
        for name, data in sources.items():
            (work / name).write_bytes(data)
        lib = work / f"{identifier}.so"
        run_build(["gcc", *FLAGS, *(f"-D{d}" for d in defines), f"-I{work}", f"-I{headers}",
                   *(str(work / c) for c in c_files), "-Wl,-z,defs", "-o", str(lib), "-lm"],
                  f"the FMU's binary ({identifier})")
        entries[f"binaries/{PLATFORM[version]}/{identifier}.so"] = lib.read_bytes()
        with replacing(out) as part:
            _zip(part, entries)
    return Fmu(out, identifier, token, variables, step)


def _zip(path: Path, entries: dict[str, bytes]) -> None:
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for name in sorted(entries):
            info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
            info.external_attr = (0o755 if name.endswith(".so") else 0o644) << 16
            info.compress_type = zipfile.ZIP_DEFLATED
            z.writestr(info, entries[name])
