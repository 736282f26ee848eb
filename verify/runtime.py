"""The compiled runtime from Python: build `runtime_c` for a robot and call it through ctypes.

The ctypes structs mirror `generated/<robot>/<robot>.h`; the C API tests and the step-by-step
comparison with the reference would both fail on a layout mismatch.
"""

from __future__ import annotations

import ctypes
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from smcgen.derive.errors import ModelError

ROOT = Path(__file__).resolve().parent.parent
RUNTIME = ROOT / "runtime_c"

LAWS = {"nsotsmc": 0, "sosmc": 1}
ESTIMATORS = {"backward": 0, "lowpass": 1}


def build(robot: str, generated: Path | None = None, build_dir: Path | None = None,
          targets: tuple[str, ...] | None = None, quiet: bool = True) -> Path:
    """Configure (once) and build the runtime for `robot`; returns the build folder."""
    generated = generated or ROOT / "generated" / robot
    if not (generated / f"{robot}.h").is_file():
        raise ModelError(str(generated), "(generated code)",
                         f"no generated code for '{robot}': run smcgen generate first")
    build_dir = build_dir or ROOT / "build" / robot
    if shutil.which("cmake") is None:
        raise ModelError("cmake", "(toolchain)", "cmake is not installed: run ./setup.sh")
    out = subprocess.DEVNULL if quiet else None
    if not (build_dir / "CMakeCache.txt").is_file():
        subprocess.run(["cmake", "-S", str(RUNTIME), "-B", str(build_dir), f"-DROBOT={robot}",
                        f"-DGENERATED_DIR={generated}", "-DCMAKE_BUILD_TYPE=Release"],
                       check=True, stdout=out)
    cmd = ["cmake", "--build", str(build_dir), "-j2"]
    for t in targets or (f"smc_{robot}_shared", f"smc_{robot}_float_shared"):
        cmd += ["--target", t]
    subprocess.run(cmd, check=True, stdout=out)
    return build_dir


def _structs(n: int, real: type) -> tuple[type, type, type]:
    class Gains(ctypes.Structure):
        _fields_ = [("phi", real * n), ("lambda_", real * n), ("k", real * n),
                    ("beta", real * n), ("tau_max", real * n), ("td", real),
                    ("estimator", ctypes.c_int), ("law", ctypes.c_int)]

    class Reference(ctypes.Structure):
        _fields_ = [("q", real * n), ("qd", real * n), ("qdd", real * n), ("qddd", real * n)]

    class State(ctypes.Structure):
        _fields_ = [("gains", Gains), ("q_prev", real * n), ("vraw_prev", real * n),
                    ("filt", real * (6 * n)), ("a_prev", real * n), ("dp_prev", real * n),
                    ("dp_prev2", real * n), ("u", real * n), ("tau", real * n),
                    ("dh_hat", real * n), ("rho", real * n), ("inv_td", real),
                    ("inv_phi", real * n), ("inv_beta_phi", real * n), ("steps", ctypes.c_ulong),
                    ("missed", ctypes.c_ulong),
                    ("initialized", ctypes.c_int)]

    return Gains, Reference, State


@dataclass
class Library:
    """One shared library of a generated robot (double or float build)."""

    robot: str
    n: int
    lib: ctypes.CDLL
    real: type
    dtype: type

    def __post_init__(self) -> None:
        self.Gains, self.Reference, self.State = _structs(self.n, self.real)
        p = ctypes.POINTER(self.real)
        L, r = self.lib, self.robot
        for name, argc in (("M0", 1), ("C0", 2), ("G0", 1), ("C0qd", 2), ("dM0dt", 2),
                           ("dC0dt", 3), ("dG0dt", 2), ("f", 2), ("dfdt", 3), ("fk", 1),
                           ("ctrl_dyn", 3)):
            fn = getattr(L, f"{r}_{name}")
            fn.argtypes = [p] * (argc + 1)
            fn.restype = None
        L[f"{r}_default_gains"].argtypes = [ctypes.POINTER(self.Gains)]
        L[f"{r}_init"].argtypes = [ctypes.POINTER(self.State), ctypes.POINTER(self.Gains), p]
        L[f"{r}_reset"].argtypes = [ctypes.POINTER(self.State), p]
        L[f"{r}_set_gains"].argtypes = [ctypes.POINTER(self.State), ctypes.POINTER(self.Gains)]
        L[f"{r}_step"].argtypes = [ctypes.POINTER(self.State), p, p,
                                   ctypes.POINTER(self.Reference), p]
        for name in ("init", "reset", "set_gains", "step"):
            L[f"{r}_{name}"].restype = ctypes.c_int

    def _ptr(self, a: np.ndarray) -> ctypes._Pointer:
        return a.ctypes.data_as(ctypes.POINTER(self.real))

    def kernel(self, name: str, *args: np.ndarray, out_size: int) -> np.ndarray:
        ins = [np.ascontiguousarray(a, dtype=self.dtype) for a in args]
        out = np.zeros(out_size, dtype=self.dtype)
        getattr(self.lib, f"{self.robot}_{name}")(*[self._ptr(a) for a in ins], self._ptr(out))
        return out.astype(np.float64)

    def default_gains(self) -> ctypes.Structure:
        g = self.Gains()
        self.lib[f"{self.robot}_default_gains"](ctypes.byref(g))
        return g


class Controller:
    """A C controller instance: `init`, then `step` every sample."""

    def __init__(self, lib: Library, law: str = "nsotsmc", estimator: str | None = None,
                 velocity_measured: bool = False) -> None:
        self.lib = lib
        self.gains = lib.default_gains()
        self.gains.law = LAWS[law]
        if estimator is not None:
            self.gains.estimator = ESTIMATORS[estimator]
        self.state = lib.State()
        self.ref = lib.Reference()
        self.velocity_measured = velocity_measured
        self._tau = np.zeros(lib.n, dtype=lib.dtype)
        self._q = np.zeros(lib.n, dtype=lib.dtype)
        self._qd = np.zeros(lib.n, dtype=lib.dtype)
        r = lib.robot
        self._step = lib.lib[f"{r}_step"]
        self._init = lib.lib[f"{r}_init"]

    def init(self, q0: np.ndarray) -> int:
        q = np.ascontiguousarray(q0, dtype=self.lib.dtype)
        return self._init(ctypes.byref(self.state), ctypes.byref(self.gains), self.lib._ptr(q))

    def step(self, q: np.ndarray, ref: tuple[np.ndarray, ...],
             qd: np.ndarray | None = None) -> tuple[int, np.ndarray]:
        n = self.lib.n
        self._q[:] = q
        for field, value in zip(("q", "qd", "qdd", "qddd"), ref, strict=True):
            ctypes.memmove(getattr(self.ref, field), np.ascontiguousarray(value, self.lib.dtype)
                           .ctypes.data, n * ctypes.sizeof(self.lib.real))
        qd_ptr = None
        if qd is not None:
            self._qd[:] = qd
            qd_ptr = self.lib._ptr(self._qd)
        status = self._step(ctypes.byref(self.state), self.lib._ptr(self._q), qd_ptr,
                            ctypes.byref(self.ref), self.lib._ptr(self._tau))
        return status, self._tau.astype(np.float64)

    def field(self, name: str) -> np.ndarray:
        return np.array(getattr(self.state, name), dtype=np.float64)


def load(robot: str, n: int, precision: str = "double", build_dir: Path | None = None) -> Library:
    build_dir = build(robot, build_dir=build_dir)
    suffix = "_float" if precision == "float" else ""
    path = build_dir / f"libsmc_{robot}{suffix}_shared.so"
    real = ctypes.c_float if precision == "float" else ctypes.c_double
    dtype = np.float32 if precision == "float" else np.float64
    return Library(robot=robot, n=n, lib=ctypes.CDLL(str(path)), real=real, dtype=dtype)
