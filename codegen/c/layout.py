"""The controller's public memory and codes, described once (the laws' part by smcgen.laws).

The header template prints these structs and codes; the generator also writes them as
`<robot>_layout.json` beside the C, and the ctypes binding (bindings/runtime.py) builds its
structures from that file, so the binding always matches the code it loads. A test compares
every offset and size with what the C compiler lays out.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from smcgen.contract import (
    ANCHORS,
    ESTIMATORS,
    MAGIC,
    MAGIC_BUSY,
    SHARED_FIELDS,
    STATUS,
    SYMBOL_SUFFIX,
)
from smcgen.laws import Gain, Law, LawError, gains_of_set


@dataclass(frozen=True)
class Field:
    name: str
    ctype: str  # "real", "int", "ulong" or the name of another struct of STRUCTS
    count: int  # multiple of N (arrays), 0 for a scalar
    doc: str

    def c_decl(self, prefix: str, upper: str) -> str:
        base = {"real": f"{prefix}_real", "int": "int", "ulong": "unsigned long"}.get(
            self.ctype, f"{prefix}_{self.ctype}")
        if not self.count:
            return f"{base} {self.name};"
        size = f"{upper}_N" if self.count == 1 else f"{self.count} * {upper}_N"
        return f"{base} {self.name}[{size}];"


# The gains every law set has, after the laws' own (the contract's shared fields).
COMMON_GAINS: tuple[Field, ...] = tuple(Field(f.name, f.ctype, 1 if f.per_joint else 0, f.doc)
                                        for f in SHARED_FIELDS)

REFERENCE: tuple[Field, ...] = (
    Field("q", "real", 1, "desired position, rad"),
    Field("qd", "real", 1, "desired velocity, rad/s"),
    Field("qdd", "real", 1, "desired acceleration, rad/s^2"),
    Field("qddd", "real", 1, "desired jerk, rad/s^3"),
)

STATE_HEAD: tuple[Field, ...] = (
    Field("gains", "gains", 0, "as validated by init/set_gains, re-checked every step"),
    Field("magic", "ulong", 0, "ROBOT_MAGIC once init succeeded: tells a state from garbage"),
    Field("q_prev", "real", 1, "position at k-1"),
    Field("vraw_prev", "real", 1, "raw velocity at k-1 (measured or differenced)"),
    Field("filt", "real", 6, "per joint: low-pass states of v, a and the TDE's E[.]; the "
          "backward estimator leaves them as they are"),
    Field("a_prev", "real", 1, "acceleration estimate at k-1"),
    Field("dp_prev", "real", 1, "df/dt + dU as applied at k-1, for the TDE (14)"),
    Field("dp_prev2", "real", 1, "the same at k-2"),
    Field("u", "real", 1, "integrated U = M0^-1 tau as applied"),
    Field("tau", "real", 1, "last applied torque, N m"),
    Field("dh_hat", "real", 1, "last TDE estimate dH/dt, for logging"),
    Field("rho", "real", 1, "last sliding variable (9), for logging"),
    Field("approach", "real", 3, "the approach's offset added to the reference: position, "
          "velocity, acceleration (N each)"),
    Field("approach_rate", "real", 0, "its rate since it was last anchored, 1/s"),
    Field("anchor", "int", 0, "ANCHOR_*: whether the next sample anchors the approach, and why"),
)
# Only when the set has a torque law: what makes a switch into it bumpless.
STATE_BLEND: tuple[Field, ...] = (
    Field("blend", "real", 1, "offset added to a torque law's output, decaying with blend_time "
                              "(left as it was while a rate law runs)"),
    Field("law_prev", "int", 0, "the law that produced tau: a change starts a blend"),
)
STATE_TAIL: tuple[Field, ...] = (
    Field("steps", "ulong", 0, "samples that produced a torque"),
    Field("missed", "ulong", 0, "samples refused in a row (any reason) since the last valid"),
    Field("faulted", "int", 0, "1 after ERR_TIMEOUT, until init or reset"),
)


def gain_field(g: Gain) -> Field:
    unit = "" if g.unit == "1" else f", {g.unit}"
    return Field(g.name, "real", 1 if g.per_joint else 0, f"{g.doc}{unit}, {g.interval()}")


def structs(laws: Sequence[Law]) -> dict[str, tuple[Field, ...]]:
    """Struct name -> fields, in memory order, for a law set. Units are SI; angles of revolute
    joints in rad."""
    blend = STATE_BLEND if any(law.kind == "torque" for law in laws) else ()
    memory = tuple(Field(f"{law.name}_{m.name}", "real", 1, f"{law.name}: {m.doc}, {m.unit}")
                   for law in laws for m in law.memory)
    state = STATE_HEAD + memory + blend + STATE_TAIL
    taken = [f.name for f in STATE_HEAD + blend + STATE_TAIL]
    for law in laws:  # a law's memory is the state's field <law>_<memory>: it must be new
        for m in law.memory:
            name = f"{law.name}_{m.name}"
            if name in taken:
                raise LawError(f"{law.folder}: memory '{m.name}' of law '{law.name}' makes the "
                               f"state field {name}, which is already the state's (or another "
                               "law's memory)")
            taken.append(name)
    return {
        "gains": tuple(gain_field(g) for g in gains_of_set(laws)) + COMMON_GAINS,
        "reference": REFERENCE,
        "state": state,
    }


def manifest(n: int, laws: Sequence[Law]) -> dict:
    """What `<robot>_layout.json` holds: enough to lay out every struct without the header,
    and what each law of the set is (its kind and its gains)."""
    return {
        "n": n,
        "structs": {name: [{"name": f.name, "type": f.ctype, "count": f.count * n}
                           for f in fields] for name, fields in structs(laws).items()},
        "status": {k: v for k, (v, _) in STATUS.items()},
        "estimators": {k: v for k, (v, _) in ESTIMATORS.items()},
        "anchors": {k: v for k, (v, _) in ANCHORS.items()},
        "laws": {law.name: law.code for law in laws},
        "law_kinds": {law.name: law.kind for law in laws},
        "law_gains": {law.name: [g.name for g in law.gains] for law in laws},
        "law_memory": {law.name: [m.name for m in law.memory] for law in laws},
        "symbol_suffix": SYMBOL_SUFFIX,
        "magic": MAGIC,
        "magic_busy": MAGIC_BUSY,
    }
