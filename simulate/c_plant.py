"""The closed loop in native code: the generated controller against a generated plant in C.

The plant is printed by the C back end (codegen/c/plant.py, from derive/plant.py: forward
dynamics with the inertial parameters as an input, so one build serves every world a campaign
draws), and compiled with runtime_c/sim/closed_loop.c (RK4, friction, disturbance, encoder,
drives) and the robot's generated sources into one shared library in the user cache, keyed by
the hash of everything that goes in. One closed-loop run is then one call (`CLoop.run`).
"""

from __future__ import annotations

import ctypes
import hashlib
import shutil
from pathlib import Path

import numpy as np
from smcgen.bindings.runtime import Controller, Library, check_generated, py_name, read_layout
from smcgen.bindings.toolchain import STRICT_C, robot_defines, run_build
from smcgen.codegen.c.plant import plant_source
from smcgen.derive.bounds import check_samples
from smcgen.derive.errors import ModelError
from smcgen.derive.robot import RobotModel
from smcgen.fileio.atomic import replace_file, replacing

from smcgen import paths
from smcgen.paths import default_generated

from .exercise import Exercise
from .loop import PlantDiverged, Run, encoder_noise
from .world import World

FLAGS = ("-O2", "-ffp-contract=off", "-fPIC", "-shared")  # no FMA: the loop's own order


_PLANTS: dict[tuple[str, str], str] = {}  # (model sha256, name) -> plant source: 0.3 s each


def _plant(model: RobotModel) -> str:
    key = (model.sha256, model.name)
    if key not in _PLANTS:
        _PLANTS[key] = plant_source(model)
    return _PLANTS[key]


def build_id(model: RobotModel, generated: Path) -> str:
    """The content digest of the native loop of `model` and `generated`: its plant, the loop's
    runtime, every generated source and the flags."""
    sim_dir = paths.runtime_dir() / "sim"
    digest = hashlib.sha256(_plant(model).encode())
    for f in [sim_dir / "closed_loop.c", sim_dir / "smc_sim.h",
              paths.runtime_dir() / "include" / "smc_robot.h", *sorted(generated.glob("*.[ch]"))]:
        digest.update(f.name.encode() + f.read_bytes())
    digest.update(" ".join(FLAGS).encode())
    return digest.hexdigest()


def build(model: RobotModel, generated: Path | None = None) -> Path:
    """The shared library of the native closed loop for `model` (built once per content)."""
    return _build(model, generated)[0]


def _build(model: RobotModel, generated: Path | None = None) -> tuple[Path, str]:
    """`build`'s library and the content digest it was built from (`build_id`)."""
    generated = (generated or default_generated(model.name)).resolve()
    check_generated(model, generated)  # so the model says what the folder holds
    if model.controller is None:
        raise ModelError(str(generated), "(generated code)", f"no generated controller for "
                         f"'{model.name}' (a dynamics-only model)")
    sim_dir = paths.runtime_dir() / "sim"
    plant = _plant(model)
    sources = sorted(generated.glob("*.c"))
    ident = build_id(model, generated)
    out_dir = paths.cache_part("sim") / f"{model.name}-{ident[:16]}"
    lib = out_dir / f"libsmc_{model.name}_sim.so"
    if lib.is_file() and _built_from(lib) == ident:
        return lib, ident  # (one of other code under this name is rebuilt in its place)
    if shutil.which("gcc") is None:
        raise ModelError("gcc", "(toolchain)", "gcc is not installed: run ./setup.sh")
    out_dir.mkdir(parents=True, exist_ok=True)
    plant_c = out_dir / f"{model.name}_plant.c"
    replace_file(plant_c, plant)  # two workers building at once both end with whole files
    with replacing(lib) as tmp:
        run_build(["gcc", *STRICT_C, *FLAGS, *robot_defines(model.name),
                   f'-DSMC_SIM_BUILD="{ident}"', f"-I{generated}",
                   f"-I{paths.runtime_dir() / 'include'}", f"-I{sim_dir}",
                   str(sim_dir / "closed_loop.c"), str(plant_c), *map(str, sources),
                   "-o", str(tmp), "-lm"], f"the native closed loop of {model.name}")
    return lib, ident


class _World(ctypes.Structure):
    _fields_ = [("theta", ctypes.c_void_p), ("viscous", ctypes.c_void_p),
                ("coulomb", ctypes.c_void_p), ("smoothing", ctypes.c_double),
                ("terms", ctypes.c_int), ("dis_amp", ctypes.c_void_p),
                ("dis_freq", ctypes.c_void_p), ("dis_weight", ctypes.c_void_p),
                ("dis_phase", ctypes.c_void_p), ("resolution", ctypes.c_void_p),
                ("noise_counts", ctypes.c_double), ("substeps", ctypes.c_int),
                ("td", ctypes.c_double), ("drive", ctypes.c_void_p),
                ("drive_flags", ctypes.c_int), ("delay", ctypes.c_int)]


def _f64(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64)


class _Packed:
    """A World as the C struct sees it (the arrays kept alive beside it)."""

    def __init__(self, world: World, td: float) -> None:
        self.arrays = [_f64(a) for a in (world.theta, world.viscous, world.coulomb,
                                         world.dis_amp, world.dis_frequency, world.dis_weight,
                                         world.dis_phase, world.resolution)]
        th, vi, co, amp, fr, we, ph, res = (a.ctypes.data for a in self.arrays)
        d = world.drives
        drive, flags, delay = None, 0, 0
        if d is not None:
            self.arrays.append(_f64(d.params))
            drive, flags, delay = self.arrays[-1].ctypes.data, d.flags, d.delay
        self.struct = _World(th, vi, co, world.coulomb_smoothing, world.dis_frequency.size, amp,
                             fr, we, ph, res, world.noise_counts, world.substeps, td, drive,
                             flags, delay)


_MARK = b"smc-sim-build:"  # runtime_c/sim/closed_loop.c's smc_sim_build


def _built_from(lib: Path) -> str | None:
    """The digest a native-loop library file says it was built from, read from its bytes (not
    loaded: the loader would keep it under its path); None if it is not one of ours."""
    try:
        data = lib.read_bytes()
    except OSError:
        return None
    at = data.find(_MARK)
    return data[at + len(_MARK):at + len(_MARK) + 64].decode(errors="replace") if at >= 0 \
        else None


def _loaded_from(handle: ctypes.CDLL) -> str | None:
    """The same digest, of the library as loaded in this process."""
    try:
        first = ctypes.c_char.in_dll(handle, "smc_sim_build")  # a char array
    except ValueError:
        return None
    text = ctypes.string_at(ctypes.addressof(first)).decode(errors="replace")
    return text[len(_MARK):] if text.startswith(_MARK.decode()) else None


class CLoop:
    """The native closed loop of one robot: `run` a whole exercise, or `advance` the plant."""

    def __init__(self, model: RobotModel, generated: Path | None = None,
                 library: Path | None = None) -> None:
        generated = generated or default_generated(model.name)
        if library is None:
            path, wanted = _build(model, generated)
        else:
            path, wanted = library, build_id(model, generated.resolve())
        handle = ctypes.CDLL(str(path))
        found = _loaded_from(handle)
        if found != wanted:  # a cached or shipped library of other code would run silently
            raise ModelError(str(path), "(native loop)", f"built from other code (build "
                             f"{(found or 'unknown')[:16]}, {model.name}'s is {wanted[:16]}): "
                             "clear the cache (smcgen cache --clear) and start again")
        self.model = model
        self.lib = Library(robot=model.name, n=model.n, lib=handle,
                           real=ctypes.c_double, dtype=np.float64,
                           layout=read_layout(generated, model.name))
        c = self.lib.lib
        p = ctypes.c_void_p
        c.smc_sim_advance.argtypes = [ctypes.POINTER(_World), p, p, p, ctypes.c_double,
                                      ctypes.c_double]
        c.smc_sim_advance.restype = None
        c.smc_sim_advance_driven.argtypes = [ctypes.POINTER(_World), p, p, ctypes.c_double,
                                             ctypes.c_double]
        c.smc_sim_advance_driven.restype = None
        c.smc_sim_run.argtypes = [ctypes.POINTER(_World), p, p, ctypes.c_long, p, p, p, p, p, p,
                                  p, p, p]
        c.smc_sim_run.restype = ctypes.c_int

    def controller(self, law: str) -> Controller:
        """A controller of this library (the same code the loop runs), default gains."""
        return Controller(self.lib, law=law)

    def advance_driven(self, world: World, x: np.ndarray, tau: np.ndarray, t: float,
                       h: float) -> np.ndarray:
        """One sample of a driven plant from x = (q, v, theta, omega, tau_m) with the drive's
        command tau held (the delay line is the run's, not this call's)."""
        assert world.drives is not None
        packed = _Packed(world, h * world.substeps)
        x, tau = _f64(x).copy(), _f64(tau)
        self.lib.lib.smc_sim_advance_driven(ctypes.byref(packed.struct), x.ctypes.data,
                                            tau.ctypes.data, t, h)
        return x

    def advance(self, world: World, q: np.ndarray, v: np.ndarray, tau: np.ndarray, t: float,
                h: float) -> tuple[np.ndarray, np.ndarray]:
        if world.drives is not None:
            raise ValueError("a driven world advances its whole state: advance_driven")
        packed = _Packed(world, h * world.substeps)
        q, v, tau = _f64(q).copy(), _f64(v).copy(), _f64(tau)
        self.lib.lib.smc_sim_advance(ctypes.byref(packed.struct), q.ctypes.data, v.ctypes.data,
                                     tau.ctypes.data, t, h)
        return q, v

    def run(self, world: World, exercise: Exercise, law: str = "nsotsmc",
            duration: float | None = None, seed: int = 1,
            gain_scale: dict[str, np.ndarray] | None = None) -> Run:
        """One closed-loop run, as simulate/loop.py's `simulate` with the same world, exercise
        and seed (the same reference table and encoder draws). `gain_scale` multiplies each
        gain it names (a population's draw: the set's spread gains) joint by joint."""
        model = self.model
        td = model.controller.sample_time
        steps = check_samples("--duration", "(option)", duration or exercise.duration, td)
        n = model.n
        refs = _f64(exercise.table(td, steps))
        noise = _f64(encoder_noise(seed, steps, n))
        ctrl = self.controller(law)
        if gain_scale is not None:
            for name, row in gain_scale.items():
                values = getattr(ctrl.gains, py_name(name))
                for i in range(n):
                    values[i] = values[i] * float(row[i])
        q = _f64(exercise.start).copy()
        logs = {k: np.zeros((steps, n)) for k in ("q", "v", "q_meas", "tau")}
        status = np.zeros(steps, dtype=np.intc)
        drive = np.zeros((steps, 3 * n)) if world.drives is not None else None
        packed = _Packed(world, td)
        rc = self.lib.lib.smc_sim_run(
            ctypes.byref(packed.struct), ctypes.addressof(ctrl.state),
            ctypes.addressof(ctrl.gains), steps, refs.ctypes.data, noise.ctypes.data,
            q.ctypes.data, *(logs[k].ctypes.data for k in ("q", "v", "q_meas", "tau")),
            status.ctypes.data, None if drive is None else drive.ctypes.data)
        if rc < 0:
            raise ModelError(model.name, "(gains)", f"the controller refused to start ({rc})")
        if rc > 0:
            raise PlantDiverged(law, (rc - 1) * td)
        return Run(subject=world.subject, controller=law, t=np.arange(steps) * td,
                   q=logs["q"], v=logs["v"], q_meas=logs["q_meas"], q_d=refs[:, 0].copy(),
                   qd_d=refs[:, 1].copy(), tau=logs["tau"], status=status.astype(int),
                   joints=exercise.joints, labels=exercise.labels, drive=drive)
