"""The compiled runtime from Python: build `runtime_c` for a robot and call it through ctypes.

The ctypes structures are built from `<robot>_layout.json`, which the generator writes from the
same description as the header (codegen/c/layout.py); a test compares them with the offsets
the C compiler lays out.
"""

from __future__ import annotations

import ctypes
import json
import shutil
import subprocess
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from smcgen.derive.errors import ModelError

from smcgen import paths
from smcgen.paths import default_generated

LAWS = ("nsotsmc", "sosmc")


def build(robot: str, generated: Path | None = None, build_dir: Path | None = None,
          targets: tuple[str, ...] | None = None, quiet: bool = True) -> Path:
    """Configure (once) and build the runtime for `robot`; returns the build folder."""
    generated = (generated or default_generated(robot)).resolve()
    if not (generated / f"{robot}.h").is_file():
        raise ModelError(str(generated), "(generated code)",
                         f"no generated code for '{robot}': run smcgen generate first")
    build_dir = build_dir or paths.build_dir(robot, generated)
    if shutil.which("cmake") is None:
        raise ModelError("cmake", "(toolchain)", "cmake is not installed: run ./setup.sh")
    out = subprocess.DEVNULL if quiet else None
    if not (build_dir / "CMakeCache.txt").is_file():
        subprocess.run(["cmake", "-S", str(paths.runtime_dir()), "-B", str(build_dir),
                        f"-DROBOT={robot}",
                        f"-DGENERATED_DIR={generated}", "-DCMAKE_BUILD_TYPE=Release"],
                       check=True, stdout=out)
    cmd = ["cmake", "--build", str(build_dir), "-j2"]
    for t in targets or (f"smc_{robot}_shared", f"smc_{robot}_float_shared"):
        cmd += ["--target", t]
    subprocess.run(cmd, check=True, stdout=out)
    return build_dir


_SCALARS = {"int": ctypes.c_int, "ulong": ctypes.c_ulong}
# Python names of C fields that are Python keywords.
_PY_NAMES = {"lambda": "lambda_"}


def structs_from_layout(layout: dict, real: type) -> dict[str, type]:
    """ctypes.Structure classes for every struct of a generated layout manifest."""
    out: dict[str, type] = {}
    for name, fields in layout["structs"].items():
        members = []
        for f in fields:
            base = real if f["type"] == "real" else _SCALARS.get(f["type"]) or out[f["type"]]
            members.append((_PY_NAMES.get(f["name"], f["name"]),
                            base * f["count"] if f["count"] else base))
        out[name] = type(name.capitalize(), (ctypes.Structure,), {"_fields_": members})
    return out


def read_layout(generated: Path, robot: str) -> dict:
    path = generated / f"{robot}_layout.json"
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ModelError(str(path), "(generated code)",
                         f"no readable layout manifest ({exc}): regenerate the folder") from None


@dataclass
class Library:
    """One shared library of a generated robot (double or float build)."""

    robot: str
    n: int
    lib: ctypes.CDLL
    real: type
    dtype: type
    layout: dict | None  # None for a dynamics-only model (kernels, no controller)

    def __post_init__(self) -> None:
        p = ctypes.POINTER(self.real)
        for name, argc in (("M0", 1), ("C0", 2), ("G0", 1), ("C0qd", 2), ("dM0dt", 2),
                           ("dC0dt", 3), ("dG0dt", 2), ("f", 2), ("dfdt", 3), ("fk", 1),
                           ("J_tool", 1), ("ctrl_dyn", 3)):
            fn = self.fn(name)
            fn.argtypes = [p] * (argc + 1)
            fn.restype = None
        if self.layout is None:
            return
        if self.layout["n"] != self.n:
            raise ModelError(self.robot, "(generated code)",
                             f"generated for {self.layout['n']} joints, the model has {self.n}")
        structs = structs_from_layout(self.layout, self.real)
        self.Gains, self.Reference, self.State = (structs[k]
                                                  for k in ("gains", "reference", "state"))
        self.status = self.layout["status"]
        self.fn("default_gains").argtypes = [ctypes.POINTER(self.Gains)]
        self.fn("init").argtypes = [ctypes.POINTER(self.State), ctypes.POINTER(self.Gains), p]
        self.fn("reset").argtypes = [ctypes.POINTER(self.State), p]
        self.fn("set_gains").argtypes = [ctypes.POINTER(self.State), ctypes.POINTER(self.Gains)]
        self.fn("step").argtypes = [ctypes.POINTER(self.State), p, p,
                                    ctypes.POINTER(self.Reference), p]
        for name in ("init", "reset", "set_gains", "step"):
            self.fn(name).restype = ctypes.c_int

    def fn(self, name: str) -> Callable[..., Any]:
        """The library's function `name`, under its symbol for this precision (ABI guard)."""
        suffix = "_f" if self.real is ctypes.c_float else ""
        if self.layout is not None:
            precision = "float" if self.real is ctypes.c_float else "double"
            suffix = self.layout["symbol_suffix"][precision]
        return self.lib[f"{self.robot}_{name}{suffix}"]

    def _ptr(self, a: np.ndarray) -> ctypes._Pointer:
        return a.ctypes.data_as(ctypes.POINTER(self.real))

    def kernel(self, name: str, *args: np.ndarray, out_size: int) -> np.ndarray:
        ins = [np.ascontiguousarray(a, dtype=self.dtype) for a in args]
        out = np.zeros(out_size, dtype=self.dtype)
        self.fn(name)(*[self._ptr(a) for a in ins], self._ptr(out))
        return out.astype(np.float64)

    def default_gains(self) -> ctypes.Structure:
        g = self.Gains()
        self.fn("default_gains")(ctypes.byref(g))
        return g


class Controller:
    """A C controller instance: `init`, then `step` every sample."""

    def __init__(self, lib: Library, law: str = "nsotsmc", estimator: str | None = None,
                 velocity_measured: bool = False) -> None:
        self.lib = lib
        self.gains = lib.default_gains()
        self.gains.law = lib.layout["laws"][law]
        if estimator is not None:
            self.gains.estimator = lib.layout["estimators"][estimator]
        self.state = lib.State()
        self.ref = lib.Reference()
        self.velocity_measured = velocity_measured
        self._tau = np.zeros(lib.n, dtype=lib.dtype)
        self._q = np.zeros(lib.n, dtype=lib.dtype)
        self._qd = np.zeros(lib.n, dtype=lib.dtype)
        self._step = lib.fn("step")
        self._init = lib.fn("init")

    def init(self, q0: np.ndarray) -> int:
        q = np.ascontiguousarray(q0, dtype=self.lib.dtype)
        return self._init(ctypes.byref(self.state), ctypes.byref(self.gains), self.lib._ptr(q))

    def set_gains(self, gains: ctypes.Structure | None = None) -> int:
        if gains is not None:
            self.gains = gains
        return self.lib.fn("set_gains")(ctypes.byref(self.state), ctypes.byref(self.gains))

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


def load(robot: str, n: int, precision: str = "double", build_dir: Path | None = None,
         generated: Path | None = None, controller: bool = True) -> Library:
    """The built library; `controller=False` for a dynamics-only model (no layout manifest)."""
    generated = generated or default_generated(robot)
    build_dir = build(robot, generated=generated, build_dir=build_dir)
    suffix = "_float" if precision == "float" else ""
    path = build_dir / f"libsmc_{robot}{suffix}_shared.so"
    real = ctypes.c_float if precision == "float" else ctypes.c_double
    dtype = np.float32 if precision == "float" else np.float64
    return Library(robot=robot, n=n, lib=ctypes.CDLL(str(path)), real=real, dtype=dtype,
                   layout=read_layout(generated, robot) if controller else None)
