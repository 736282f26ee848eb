"""Typed, path-recording access to the TOML tables of the project's data files.

`read_toml` reads a file (size-capped, UTF-8, any defect a `ModelError` naming the file);
`TableReader` hands out its fields as numbers, exact expressions (the whitelisted grammar of
derive/expr.py, never `eval`), angles and vectors, each failure naming the field's path
(`links[2].inertia`), and refuses unknown keys. The model file (derive/model.py) and the
scenario file (simulate/scenario.py) are both read through it.
"""

from __future__ import annotations

import difflib
import math
import tomllib
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import sympy as sp

from .errors import ModelError
from .expr import ExprError, parse_value
from .files import read_bytes
from .robot import Origin

ANGLE_SCALE = {"rad": sp.Integer(1), "deg": sp.pi / 180}
MAX_FILE_BYTES = 1 << 20  # a model file is a few KiB; anything near this is not one


class TableReader:
    """Typed access to a TOML table that records the field path for error messages."""

    def __init__(self, file: str, table: Mapping[str, Any], path: str) -> None:
        if not isinstance(table, Mapping):
            raise ModelError(file, path or "(top level)", "expected a table")
        self.file, self.table, self.path = file, table, path
        self.used: set[str] = set()
        self.snap_tolerance = SNAP_TOLERANCE  # set from [robot] snap_tolerance by the loader

    def field(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def fail(self, key: str, reason: str) -> ModelError:
        return ModelError(self.file, self.field(key), reason)

    def has(self, key: str) -> bool:
        return key in self.table

    def raw(self, key: str, default: Any = ...) -> Any:
        self.used.add(key)
        if key not in self.table:
            typo = difflib.get_close_matches(key, [k for k in self.table if k not in self.used],
                                             n=1, cutoff=0.75)
            if typo:
                raise self.fail(typo[0], f"unknown field (did you mean '{key}'?)")
            if default is ...:
                raise self.fail(key, "missing required field")
            return default
        return self.table[key]

    def sub(self, key: str) -> TableReader:
        r = TableReader(self.file, self.raw(key), self.field(key))
        r.snap_tolerance = self.snap_tolerance
        return r

    def items(self, key: str) -> list[TableReader]:
        value = self.raw(key)
        if not isinstance(value, list) or not value:
            raise self.fail(key, "expected a non-empty array of tables")
        out = [TableReader(self.file, v, f"{self.field(key)}[{i}]") for i, v in enumerate(value)]
        for r in out:
            r.snap_tolerance = self.snap_tolerance
        return out

    def text(self, key: str, choices: Sequence[str] | None = None, default: Any = ...) -> str:
        value = self.raw(key, default)
        if not isinstance(value, str):
            raise self.fail(key, f"expected a string, got {type(value).__name__}")
        if choices is not None and value not in choices:
            raise self.fail(key, f"'{value}' is not one of {', '.join(choices)}")
        return value

    def exact(self, key: str, names: Mapping[str, sp.Expr], default: Any = ...) -> sp.Expr:
        try:
            return parse_value(self.raw(key, default), names)
        except ExprError as exc:
            raise self.fail(key, str(exc)) from None

    def real(self, key: str, names: Mapping[str, sp.Expr], *, default: Any = ...,
             positive: bool = False, nonneg: bool = False) -> float:
        value = float(self.exact(key, names, default))
        if positive and not value > 0:
            raise self.fail(key, f"must be positive, got {value:g}")
        if nonneg and not value >= 0:
            raise self.fail(key, f"must be non-negative, got {value:g}")
        problem = float_range_problem(value)
        if problem:
            raise self.fail(key, problem)
        return value

    def angle(self, key: str, names: Mapping[str, sp.Expr], unit: str,
              snapped: list[str]) -> sp.Expr:
        """A rotation angle in rad from a value in the file's angle_unit, snapped to an exact
        multiple of pi/2 within SNAP_TOLERANCE (the field is appended to `snapped`)."""
        return self._snapped(key, to_rad(self, key, self.exact(key, names), unit), snapped)

    def _snapped(self, key: str, value: sp.Expr, snapped: list[str]) -> sp.Expr:
        exact = snap_right_angle(value, self.snap_tolerance)
        if exact is None:
            return value
        snapped.append(self.field(key))
        return exact

    def vector(self, key: str, names: Mapping[str, sp.Expr], size: int,
               default: Any = ...) -> list[sp.Expr]:
        value = self.raw(key, default)
        if not isinstance(value, list) or len(value) != size:
            raise self.fail(key, f"expected an array of {size} values")
        out = []
        for i, v in enumerate(value):
            try:
                out.append(parse_value(v, names))
            except ExprError as exc:
                raise ModelError(self.file, f"{self.field(key)}[{i}]", str(exc)) from None
            problem = float_range_problem(float(out[-1]))
            if problem:
                raise ModelError(self.file, f"{self.field(key)}[{i}]", problem)
        return out

    def length(self, key: str, names: Mapping[str, sp.Expr], scale: sp.Expr) -> sp.Expr:
        value = self.exact(key, names) * scale
        problem = float_range_problem(float(value))
        if problem:
            raise self.fail(key, problem)
        return value

    def origin(self, key: str, names: Mapping[str, sp.Expr], unit: str, scale: sp.Expr,
               snapped: list[str]) -> Origin:
        """`{xyz = [..], rpy = [..]}` (both optional, zero by default), as URDF's <origin>."""
        o = self.sub(key)
        zero = [0, 0, 0]
        xyz = [v * scale for v in o.vector("xyz", names, 3, default=zero)]
        rpy = [o._snapped(f"rpy[{i}]", to_rad(o, f"rpy[{i}]", v, unit), snapped)
               for i, v in enumerate(o.vector("rpy", names, 3, default=zero))]
        o.done()
        return Origin(tuple(xyz), tuple(rpy))  # type: ignore[arg-type]

    def axis(self, key: str, names: Mapping[str, sp.Expr]) -> tuple[sp.Expr, sp.Expr, sp.Expr]:
        """A unit vector (within 1e-9); exactly normalised, so [0, 0, 1] stays exact."""
        v = self.vector(key, names, 3, default=[0, 0, 1])
        norm2 = sum(x * x for x in v)
        if not abs(math.sqrt(float(norm2)) - 1.0) <= 1e-9:
            raise self.fail(key, f"must be a unit vector, its norm is {math.sqrt(float(norm2)):g}")
        if norm2 != 1:
            v = [x / sp.sqrt(norm2) for x in v]
        return tuple(v)  # type: ignore[return-value]

    def per_joint(self, key: str, names: Mapping[str, sp.Expr], n: int,
                  positive: bool = True) -> np.ndarray:
        value = self.raw(key)
        values = (self.vector(key, names, n) if isinstance(value, list)
                  else [self.exact(key, names)] * n)
        arr = np.array([float(v) for v in values])
        if positive and not np.all(arr > 0):
            raise self.fail(key, "every value must be positive")
        for v in arr:
            problem = float_range_problem(float(v))
            if problem:
                raise self.fail(key, problem)
        return arr

    def done(self) -> None:
        unknown = sorted(set(self.table) - self.used)
        if unknown:
            raise self.fail(unknown[0], "unknown field (a typo?)")


FLOAT_MIN_NORMAL, FLOAT_MAX = 1.1754943508222875e-38, 3.4028234663852886e38


def float_range_problem(value: float) -> str | None:
    """Every number that reaches the generated C must survive its float build."""
    if value != 0 and not FLOAT_MIN_NORMAL <= abs(value) <= FLOAT_MAX:
        return (f"{value:g} is outside the range of float ({FLOAT_MIN_NORMAL:.3g} to "
                f"{FLOAT_MAX:.3g} in magnitude), which the float build of the C needs")
    return None


def to_rad(r: TableReader, key: str, value: sp.Expr, unit: str) -> sp.Expr:
    if unit == "deg" and value.has(sp.pi):
        raise r.fail(key, "uses pi, but angle_unit is \"deg\" (pi/2 would mean 1.57 degrees): "
                     "write degrees, or set angle_unit = \"rad\"")
    return value * ANGLE_SCALE[unit]


# rad: an angle this close to a multiple of pi/2 is that multiple. The default absorbs what
# printing a double does (1.5707963267948966 is 6e-17 off, 15 digits of 3 pi/2 are 3e-15 off)
# and nothing a model means: Kinova's URDF writes 3.14159265359, 2e-13 off pi, and snapping that
# moves its free acceleration 4e-12 away from Pinocchio's reading of the same file. A file
# whose author meant pi with 12 digits says so with `[robot] snap_tolerance`.
SNAP_TOLERANCE = 1e-14
MAX_SNAP_TOLERANCE = 1e-6


def snap_right_angle(value: sp.Expr, tolerance: float) -> sp.Expr | None:
    """k pi/2 if `value` is within `tolerance` of it but not exactly it, else None.
    Twists read from URDF or CAD (1.5707963267948966) then give exact 0 and ±1 in the
    rotations, and the kernels cost what their hand-written twin's do."""
    k = round(float(value) / (math.pi / 2))
    exact = sp.Integer(k) * sp.pi / 2
    if abs(float(value) - float(exact)) <= tolerance and not (value - exact).is_zero:
        return exact
    return None


def read_regular_file(file: str) -> bytes:
    return read_bytes(file, MAX_FILE_BYTES, "a model file")


def read_toml(file: str, data: bytes | None = None) -> dict[str, Any]:
    """A data file's TOML document (from `data` if given, the file's bytes); any defect is a
    `ModelError` naming the file."""
    data = read_regular_file(file) if data is None else data
    try:
        return tomllib.loads(data.decode("utf-8-sig"))
    except UnicodeDecodeError:
        raise ModelError(file, "(file)", "not UTF-8 text") from None
    except tomllib.TOMLDecodeError as exc:
        raise ModelError(file, "(syntax)", f"invalid TOML: {exc}") from None
    except RecursionError:
        raise ModelError(file, "(syntax)", "arrays or tables nested too deeply") from None
    except ValueError as exc:  # e.g. an integer of thousands of digits
        raise ModelError(file, "(syntax)", f"unreadable value: {exc}") from None
