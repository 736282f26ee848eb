"""The control laws: each declared once, in a folder of its own.

A law folder (`laws/<name>/`, or any folder on SMCGEN_LAW_PATH) holds

- `__init__.py` with `LAW = Law(...)`: its gains (units, ranges, defaults), the kernels its C
  calls, what kind of output it computes, and `reference`, its step written in numpy from the
  paper or the textbook, never from the C;
- `step.c.j2`, its C fragment, a Jinja template the back end renders into the controller: one
  `static void law_<name>(const law_in *x, real out[N])`. (`step.c`, the name before it was
  called a template, is still read on SMCGEN_LAW_PATH.)

Everything that knows a law reads this registry: the model file's `[controller]` reader, the
generated header, layout and `gains_valid`, the controller's dispatch, the Python reference,
verify, the bindings and the simulations. See docs/extending.md ("Adding a law").
"""

from __future__ import annotations

import importlib
import importlib.util
import math
import os
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from smcgen.contract import (  # re-exported: a law's module declares its gains from here
    APPROACH,
    BLEND_TIME,
    RESERVED,
    Gain,
)

# What a law's step computes. "rate": dU, the derivative of U = M0^-1 tau (the sliding-mode
# laws of the paper: tau = M0 (U + td dU), continuous by construction); "torque": tau itself.
KINDS = ("rate", "torque")
DEFAULT_LAWS = ("nsotsmc", "sosmc")
LAW_PATH = "SMCGEN_LAW_PATH"
_NAME = re.compile(r"[a-z][a-z0-9_]{0,23}")


@dataclass(frozen=True)
class LawMemory:
    """One array of N a law keeps between samples (the state struct's `<law>_<name>`)."""

    name: str
    unit: str
    doc: str


@dataclass(frozen=True)
class LawInput:
    """What a law's reference step sees at sample k (the C fragment's `law_in`)."""

    q: np.ndarray
    v: np.ndarray  # the estimator's velocity
    a: np.ndarray  # and acceleration
    ref: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]  # q_d, qd_d, qdd_d, qddd_d
    dh: np.ndarray  # the TDE estimate (14) from the shared memory
    gains: dict[str, Any]  # name -> array (per joint) or float
    td: float
    dyn: Any  # M(q), G(q), nle(q, v) = C0 v + G0, dfdt(q, v, a): the oracle's Pinocchio
    mem: dict[str, np.ndarray] = field(default_factory=dict)  # its memory at k-1, by name


@dataclass(frozen=True)
class LawOutput:
    """What a law's reference step returns at sample k (the C fragment's `out`, `x->rho`,
    `x->dh` and `x->mem`)."""

    out: np.ndarray  # dU (kind "rate") or tau (kind "torque")
    rho: np.ndarray  # the law's sliding variable, for the log (zeros if it has none)
    dh: np.ndarray  # the TDE estimate the law used (zeros if it uses none)
    mem: dict[str, np.ndarray] = field(default_factory=dict)  # its memory at k, by name


@dataclass(frozen=True)
class Law:
    """One control law, as its folder declares it (`LAW = Law(...)` in its `__init__.py`;
    docs/extending.md, "Adding a law"): the gains its C reads, the kernels it calls, its numpy
    reference, and what the tools read instead of inferring it from names (switching, spread,
    role, label, color, helpers). The registry checks every field when it loads the folder."""

    name: str
    code: int  # the value of gains.law: stable per law, whatever set a firmware holds
    title: str
    kind: str  # one of KINDS
    gains: tuple[Gain, ...]  # its own, in struct order; a name two laws share means one gain
    kernels: tuple[str, ...]  # kernels its C fragment calls, besides what the shared step gives
    reference: Callable[[LawInput], LawOutput]
    table: str | None = None  # its gains' table: [controller.<table>]; None: [controller]
    tracks: bool = True  # follows the reference trajectory (False: the teach mode)
    memory: tuple[LawMemory, ...] = ()  # what it keeps between samples, beyond the shared state
    # What the tools would otherwise infer from names:
    switching: str | None = None  # a rate law's K of dU's -K sign(rho) term (verify's float
    #   check takes out the jumps a sign flip of rho makes); None: no such term
    spread: tuple[str, ...] = ()  # per-joint gains a campaign's --gain-spread scales, each by
    #   its own factor per joint ~ Uniform(1 - s, 1 + s)
    role: str | None = None  # in the paper's comparison: "proposed" or "baseline" (ROLES)
    label: str = ""  # its short name in tables and figures ("" : its name)
    color: str = "k"  # its colour in figures (a matplotlib colour)
    helpers: tuple[str, ...] = ()  # shared C helpers its fragment calls (HELPERS)
    folder: Path | None = None  # set by the registry

    @property
    def short(self) -> str:
        return self.label or self.name

    @property
    def fragment_path(self) -> Path:
        """Its C fragment's file: the folder's step.c.j2 (or a user law's legacy step.c)."""
        assert self.folder is not None
        return fragment_file(self.folder) or self.folder / FRAGMENT

    @property
    def fragment(self) -> str:
        return self.fragment_path.read_text()

    @property
    def builtin(self) -> bool:
        """Shipped in this package (built and tested with it), not found on SMCGEN_LAW_PATH."""
        return self.folder is not None and self.folder.parent == Path(__file__).parent


class LawError(Exception):
    """A law folder or a law set that cannot be used (the message says which and why)."""


# The shared step's C helpers a fragment may call (codegen/c/templates/controller_numbers.c.j2
# and controller_solve.c.j2): each is emitted only when a law of the set declares it, or the
# step needs it anyway (solve_spd, with a rate law).
HELPERS = {"sign_of": "real sign_of(real x): -1, 0 or 1",
           "solve_spd": "bool solve_spd(const real M[N * N], const real b[N], real x[N]): M x = b "
                        "by LDL^T, false if M is not positive definite"}
ROLES = ("proposed", "baseline")  # the paper's comparison: N-SSOTSMC against SOSMC
_COMMENT = re.compile(r"/\*.*?\*/|//[^\n]*", re.S)


FRAGMENT = "step.c.j2"  # a law folder's C fragment, a template of the C back end
LEGACY_FRAGMENT = "step.c"  # its name before it was called one, still read on SMCGEN_LAW_PATH


def fragment_file(folder: Path) -> Path | None:
    """The folder's C fragment, if it holds one. A built-in law's is step.c.j2 (a stale
    step.c an old install left beside it is no law's); a user's may be the legacy name, but
    not both at once, since which one generates would be a guess."""
    new, old = folder / FRAGMENT, folder / LEGACY_FRAGMENT
    if folder.parent == Path(__file__).parent:
        return new if new.is_file() else None
    if new.is_file() and old.is_file():
        raise LawError(f"{folder}: holds both {FRAGMENT} and {LEGACY_FRAGMENT} (the fragment's "
                       f"name before it was a template): keep {FRAGMENT}")
    return new if new.is_file() else old if old.is_file() else None


def _load_folder(folder: Path) -> Law:
    init = folder / "__init__.py"
    if not init.is_file() or fragment_file(folder) is None:
        raise LawError(f"{folder}: a law folder holds __init__.py and {FRAGMENT}")
    if folder.parent == Path(__file__).parent:  # built in: one module object per law
        module = importlib.import_module(f"{__name__}.{folder.name}")
    else:  # a law of the user's, by path (its folder's name is the law's)
        spec = importlib.util.spec_from_file_location(f"smcgen_user_law_{folder.name}", init)
        if spec is None or spec.loader is None:
            raise LawError(f"{init}: cannot be loaded as a Python module")
        module = importlib.util.module_from_spec(spec)
        try:
            spec.loader.exec_module(module)
        except KeyboardInterrupt:
            raise
        except BaseException as exc:  # a user's module: whatever it raises, sys.exit included
            # (which would end every command with its status: a CI gate passing unverified)
            raise LawError(f"{init}: {type(exc).__name__}: {exc} (while loading the law; a "
                           "law module may not end the process)") from None
    law = getattr(module, "LAW", None)
    if not isinstance(law, Law):
        raise LawError(f"{init}: defines no LAW = Law(...)")
    return _checked(Law(**{**law.__dict__, "folder": folder}))


def _identifier(x: object) -> bool:
    return isinstance(x, str) and bool(_NAME.fullmatch(x)) and x not in C_KEYWORDS


def _number(x: object) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and not math.isnan(x)


def _checked(law: Law) -> Law:
    """Every declaration a law's C and its model-file keys are made from, checked when the law
    is loaded, each refusal naming the law's folder and the field: what the generator would
    otherwise turn into C that does not compile, or into a range that refuses every value."""
    where = str(law.folder)
    if (not _identifier(law.name) or law.name in RESERVED_LAWS or law.folder is None
            or law.folder.name != law.name):
        raise LawError(f"{where}: the law's name {law.name!r} must be its folder's, a lowercase "
                       "C identifier of at most 24 characters, not a C or C++ keyword nor one "
                       f"of {', '.join(sorted(RESERVED_LAWS))} (the generated code's own)")
    if not isinstance(law.title, str):
        raise LawError(f"{where}: title {law.title!r} is not a string")
    if law.kind not in KINDS:
        raise LawError(f"{where}: kind '{law.kind}' is not one of {', '.join(KINDS)}")
    if isinstance(law.code, bool) or not isinstance(law.code, int) or not 0 <= law.code <= 255:
        raise LawError(f"{where}: code {law.code!r} is not an integer in 0..255")
    if not all(isinstance(k, str) for k in law.kernels):
        raise LawError(f"{where}: kernels must be kernel names (codegen/generate.py checks "
                       "that each is one)")
    names = [m.name for m in law.memory]
    for m in law.memory:
        if not _identifier(m.name):
            raise LawError(f"{where}: memory name {m.name!r} is not a C identifier (or is a "
                           "C or C++ keyword)")
        if names.count(m.name) > 1:
            raise LawError(f"{where}: memory '{m.name}' is declared twice")
    gains = [g.name for g in law.gains]
    for g in law.gains:
        if not _identifier(g.name) or g.name in RESERVED:
            raise LawError(f"{where}: gain name {g.name!r} is reserved (a field every gains "
                           "struct has, or the code's own name), a C or C++ keyword, or not a "
                           "C identifier")
        if gains.count(g.name) > 1:
            raise LawError(f"{where}: gain '{g.name}' is declared twice")
        if not (_number(g.low) and _number(g.high)) or not g.low < g.high:
            raise LawError(f"{where}: gain {g.name}'s range low={g.low!r}, high={g.high!r}: "
                           "both must be numbers, low below high")
        if g.default is not None and (not _number(g.default) or g.problem(g.default)):
            raise LawError(f"{where}: gain {g.name}'s default "
                           f"{g.problem(g.default) if _number(g.default) else repr(g.default)}")
    _check_roles(law, where)
    fragment = law.fragment
    code = _COMMENT.sub(" ", fragment)
    for h in law.helpers:
        if h not in HELPERS:
            raise LawError(f"{where}: helper {h!r} is not one of the shared step's "
                           f"({', '.join(HELPERS)})")
    for h in HELPERS:
        if h not in law.helpers and re.search(rf"\b{h}\s*\(", code):
            raise LawError(f"{law.fragment_path}: calls {h}() but the law does not declare "
                           f"it (helpers=(\"{h}\",) in LAW = Law(...)): {HELPERS[h]}")
    if not re.search(rf"\bstatic\s+void\s+law_{law.name}\s*\(", fragment):
        raise LawError(f"{law.fragment_path}: defines no static void law_{law.name}(const "
                       "law_in *x, real out[N]) (the function the controller calls)")
    return law


def _check_roles(law: Law, where: str) -> None:
    """The declarations the tools read instead of a gain's name: each names a gain of the law
    that has the shape its use needs."""
    own = {g.name: g for g in law.gains}
    if law.switching is not None:
        g = own.get(law.switching)
        if g is None or not g.per_joint or law.kind != "rate":
            raise LawError(f"{where}: switching {law.switching!r} must name a per-joint gain of "
                           "a rate law (the K of dU's -K sign(rho) term)")
    for name in law.spread:
        if name not in own or not own[name].per_joint or law.spread.count(name) > 1:
            raise LawError(f"{where}: spread {name!r} must name a per-joint gain of the law, "
                           "once")
    if law.role is not None and law.role not in ROLES:
        raise LawError(f"{where}: role {law.role!r} is not one of {', '.join(ROLES)}")
    if not isinstance(law.label, str) or not isinstance(law.color, str) or not law.color:
        raise LawError(f"{where}: label and color must be strings (a matplotlib colour)")


# Law names whose generated identifiers are the code's own: law_in (the input struct),
# <ROBOT>_LAW_CODES and <ROBOT>_LAW_NAMES (header.h.j2).
RESERVED_LAWS = frozenset({"in", "codes", "names"})
# C11 and C++20 keywords: a gain, memory or law of such a name is C one of the two cannot build
# (the generated header is included from C++ too: codegen/c/templates/eigen.hpp.j2).
C_KEYWORDS = frozenset((
    "auto", "break", "case", "char", "const", "continue", "default", "do", "double", "else",
    "enum", "extern", "float", "for", "goto", "if", "inline", "int", "long", "register",
    "restrict", "return", "short", "signed", "sizeof", "static", "struct", "switch", "typedef",
    "union", "unsigned", "void", "volatile", "while", "_Alignas", "_Alignof", "_Atomic", "_Bool",
    "_Complex", "_Generic", "_Imaginary", "_Noreturn", "_Static_assert", "_Thread_local",
    "alignas", "alignof", "and", "and_eq", "asm", "bitand", "bitor", "bool", "catch", "char8_t",
    "char16_t", "char32_t", "class", "co_await", "co_return", "co_yield", "compl", "concept",
    "consteval", "constexpr", "constinit", "const_cast", "decltype", "delete", "dynamic_cast",
    "explicit", "export", "false", "friend", "mutable", "namespace", "new", "noexcept", "not",
    "not_eq", "nullptr", "operator", "or", "or_eq", "private", "protected", "public",
    "reinterpret_cast", "requires", "static_assert", "static_cast", "template", "this",
    "thread_local", "throw", "true", "try", "typeid", "typename", "using", "virtual", "wchar_t",
    "xor", "xor_eq"
))


def _folders() -> list[Path]:
    here = Path(__file__).parent
    out = sorted(p for p in here.iterdir() if (p / FRAGMENT).is_file())
    for entry in os.environ.get(LAW_PATH, "").split(os.pathsep):
        if not entry:
            continue
        root = Path(entry)
        if not root.is_dir():
            raise LawError(f"{entry}: on {LAW_PATH} but not a folder (it lists folders that "
                           "hold law folders)")
        if fragment_file(root) is not None:
            raise LawError(f"{entry}: on {LAW_PATH} is a law folder itself; the path lists "
                           f"the folders that hold law folders: {root.resolve().parent}")
        out += sorted(p for p in root.iterdir() if p.is_dir() and fragment_file(p) is not None)
    return out


_CACHE: dict[tuple[str, ...], dict[str, Law]] = {}


def registry() -> dict[str, Law]:
    """Every law found: the built-in ones, then those on SMCGEN_LAW_PATH; by name."""
    folders = _folders()
    key = tuple(str(f) for f in folders)
    if key not in _CACHE:
        laws: dict[str, Law] = {}
        for folder in folders:
            law = _load_folder(folder)
            if law.name in laws:
                raise LawError(f"{folder}: a second law named '{law.name}' "
                               f"(the first in {laws[law.name].folder})")
            clash = next((o for o in laws.values() if o.code == law.code), None)
            if clash:
                raise LawError(f"{folder}: code {law.code} is already {clash.name}'s")
            laws[law.name] = law
        _CACHE[key] = laws
    return _CACHE[key]


def law_set(names: Sequence[str]) -> tuple[Law, ...]:
    """The laws `names` stands for, checked to fit together (gains of one name agree)."""
    known = registry()
    unknown = [n for n in names if n not in known]
    if unknown:
        raise LawError(f"unknown law '{unknown[0]}': known are {', '.join(known)} "
                       f"(a law of your own: its folder on {LAW_PATH})")
    if len(set(names)) != len(names) or not names:
        raise LawError("laws must be a non-empty list without repeats")
    laws = tuple(known[n] for n in names)
    gains_of_set(laws)
    return laws


def gains_of_set(laws: Sequence[Law]) -> tuple[Gain, ...]:
    """The law gains of a set, each once, in the order the laws declare them; then blend_time
    when a torque law is present, then the approach's gains every set has."""
    out: dict[str, Gain] = {}
    for law in laws:
        for g in law.gains:
            if g.name in out and out[g.name] != g:
                raise LawError(f"{law.folder}: gain '{g.name}' differs from the one of that "
                               "name another law of the set declares")
            out.setdefault(g.name, g)
    if any(law.kind == "torque" for law in laws):
        out[BLEND_TIME.name] = BLEND_TIME
    for g in APPROACH:
        out[g.name] = g
    return tuple(out.values())


def spread_gains(laws: Sequence[Law]) -> tuple[str, ...]:
    """The gains a campaign's gain spread scales in a set: each law's `spread`, each name once,
    in the order the laws declare them."""
    return tuple(dict.fromkeys(name for law in laws for name in law.spread))


def helpers_of_set(laws: Sequence[Law]) -> tuple[str, ...]:
    """The shared C helpers the set's fragments call, in HELPERS' order."""
    wanted = {h for law in laws for h in law.helpers}
    return tuple(h for h in HELPERS if h in wanted)


def by_role(laws: Sequence[Law], role: str) -> Law | None:
    """The set's law of `role` (ROLES), or None."""
    return next((law for law in laws if law.role == role), None)


def paper_pair() -> tuple[str, str]:
    """The paper's comparison, proposed then baseline, as the built-in laws declare it."""
    known = [law for law in registry().values() if law.builtin]
    proposed, baseline = by_role(known, "proposed"), by_role(known, "baseline")
    assert proposed is not None and baseline is not None, "a built-in law of each role"
    return proposed.name, baseline.name
