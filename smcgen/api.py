"""The Python API, for CI pipelines and notebooks: the same steps as the command line.

    from smcgen import api
    model = api.load("models/my_arm.toml")          # or a shipped robot: api.load("puma560")
    folder = api.generate(model, "firmware/gen")    # writes only files smcgen owns
    assert api.check(model, folder) == ""           # '' when the folder is current
    report = api.verify(model, folder, states=500)  # the content of `smcgen verify --json`
    assert report["passed"]
    table = api.simulate(model, folder, duration=2.0)  # the content of `smcgen simulate --json`
    ident = api.identify(model, "bench/data.csv", "models/my_arm_identified.toml")

Errors in the user's input raise `smcgen.derive.errors.ModelError` (file, field, reason).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from smcgen import paths
from smcgen.derive.model import load_model
from smcgen.derive.robot import RobotModel

ModelLike = RobotModel | str | Path


def load(model: ModelLike) -> RobotModel:
    """A validated model from a file, or from the name of a shipped robot."""
    if isinstance(model, RobotModel):
        return model
    shipped = paths.shipped_model(str(model)) if not Path(model).exists() else None
    return load_model(shipped or model)


def generate(model: ModelLike, out: str | Path | None = None, kernels: str = "all") -> Path:
    """Generate into `out` (default `./generated/<robot>`); returns the folder. `kernels`:
    "all", "controller" (what firmware needs) or a comma-separated list."""
    from smcgen.codegen.generate import generate as generate_files
    from smcgen.fileio.folder import write

    m = load(model)
    folder = Path(out) if out is not None else paths.default_generated(m.name)
    gen = generate_files(m, kernels=kernels)
    check_laws(m, gen)
    write(gen.files, folder, m.name)
    return folder


def check_laws(model: RobotModel, gen) -> None:
    """Compile a law from SMCGEN_LAW_PATH before its folder is written, so a law that does not
    build is refused with nothing written (the built-in laws are built by the test suite):
    bindings/toolchain.py's check_law_build."""
    import shutil

    from smcgen.bindings.toolchain import check_law_build
    from smcgen.laws import law_set

    if model.controller is None or shutil.which("gcc") is None:
        return
    if not all(law.builtin for law in law_set(model.controller.laws)):
        check_law_build(gen.files, gen.law_lines, model.name)


def check(model: ModelLike, folder: str | Path | None = None, kernels: str = "all") -> str:
    """An empty string if `folder` holds exactly what the model generates, else a diff (and
    the files that do not belong)."""
    from smcgen.codegen.generate import generate as generate_files
    from smcgen.fileio.folder import stale_diff

    m = load(model)
    target = Path(folder) if folder is not None else paths.default_generated(m.name)
    return stale_diff(generate_files(m, kernels=kernels).files, target)


def verify(model: ModelLike, folder: str | Path | None = None, states: int = 1000,
           loop_seconds: float | None = None) -> dict[str, Any]:
    """The generated C in `folder` against Pinocchio and the reference; `smcgen verify --json`."""
    from smcgen.verify.checks import run_checks

    m = load(model)
    target = Path(folder) if folder is not None else None
    return run_checks(m, states=states, loop_seconds=loop_seconds, generated=target).to_json()


def simulate(model: ModelLike, folder: str | Path | None = None, subjects: str = "all",
             controllers: str = "all", plant: str = "c", duration: float | None = None,
             actuators: bool = False) -> dict[str, Any]:
    """The model's laws in closed loop on its scenario's worlds (`smcgen simulate --json`):
    `folder` the generated C the controllers run (default: generated for the run), `plant` one
    of c (the native loop), pinocchio, mujoco; `actuators` adds the scenario's drives to every
    world."""
    from smcgen.derive.errors import ModelError
    from smcgen.simulate.comparison import run_comparison
    from smcgen.simulate.scenario import load_scenario

    m = load(model)
    if m.controller is None:
        raise ModelError(m.path, "controller", "the model has no [controller] section: it is "
                         "dynamics-only (add one to simulate it)")
    if plant not in ("c", "pinocchio", "mujoco"):
        raise ModelError(m.path, "plant", f"'{plant}' is not a plant (c, pinocchio, mujoco)")
    scenario = load_scenario(m)
    if actuators:
        scenario = scenario.actuated()
    target = Path(folder) if folder is not None else None
    return run_comparison(m, subjects=subjects, controllers=controllers, duration=duration,
                          generated=target, plant=plant, scenario=scenario).to_json()


def identify(model: ModelLike, data: str | Path, out: str | Path, cutoff_hz: float = 10.0,
             coulomb_smoothing: float = 0.0, name: str | None = None) -> RobotModel:
    """Identify the inertial and friction parameters from a data CSV (`smcgen identify`) and
    write the identified model file to `out`; returns it, loaded. It runs with the command's
    pinned numerics (smcgen/pinned.py), so the file is the command's, byte for byte."""
    from smcgen import pinned

    return pinned.call(_identify, load(model), str(data), Path(out), cutoff_hz,
                       coulomb_smoothing, name)


def _identify(m: RobotModel, data: str, out: Path, cutoff_hz: float, coulomb_smoothing: float,
              name: str | None) -> RobotModel:
    from smcgen.identify.model_file import write_identified
    from smcgen.identify.workflow import identify_file

    ident = identify_file(m, data, cutoff_hz=cutoff_hz, smoothing=coulomb_smoothing)
    return write_identified(m, ident.estimate, data, out, name or f"{m.name}_identified")
