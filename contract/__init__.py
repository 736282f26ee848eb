"""The controller's contract: what the generated C, its bindings, the Python reference,
verify, the simulations and the FMUs agree on, each spelt here once.

- `Gain`, one field of the `gains` struct (its unit, range and default), and the gains every
  law set shares: the estimator's, the approach's and the torque laws' blend;
- `SHARED_FIELDS`, the gains struct's fields after the laws' own;
- `STATUS`, the codes init, reset, set_gains and step return, and one name per code;
- `ESTIMATORS`, the velocity and acceleration estimators and their codes;
- `ANCHORS`, the codes of `state.anchor` (the approach's anchor, the first samples after init);
- `MAGIC`, the controller's functions and the float build's symbol suffix.

It is below every other package (laws, derive, codegen, oracle, verify, simulate, fmu import
it; it imports none of them): the C back end prints it, the others read it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

PRECISIONS = ("double", "float")  # what the generated code builds in


@dataclass(frozen=True)
class Gain:
    """One gain of the `gains` struct: per joint (an array of N) or a scalar."""

    name: str  # C field and model-file key
    unit: str
    doc: str
    default: float | None = None  # None: the model file must give it
    low: float = 0.0  # valid range; open ends unless *_closed
    high: float = math.inf
    low_closed: bool = False
    high_closed: bool = False
    per_joint: bool = True

    def problem(self, value: float, precisions: Sequence[str] = PRECISIONS) -> str | None:
        """Why `value` is out of range in one of `precisions`, or None. A model file's value must
        lie in the range in every precision the code builds in: 1.99999999 rounds to 2 in
        single precision, which the float build's open bound refuses."""
        for precision in precisions:
            # the value and the bounds as the build holds them (its R(1e-06) is 9.99999997e-07)
            with np.errstate(over="ignore"):  # beyond float's range: inf, refused below
                x, low, high = (float(np.float32(v)) if precision == "float" else float(v)
                                for v in (value, self.low, self.high))
            lo = x >= low if self.low_closed else x > low
            hi = x <= high if self.high_closed else x < high
            if not (math.isfinite(x) and lo and hi):
                rounded = (f" (in single precision it is {x:.9g})"
                           if x != value and not math.isnan(value) else "")
                return f"must {self.range_text()}, got {float(value)!r}{rounded}"
        return None

    def range_text(self) -> str:
        """The range in words, as error messages and the docs say it."""
        low = f"{'>=' if self.low_closed else '>'} {self.low:g}"
        if math.isinf(self.high):
            return "be positive" if low == "> 0" else f"be {low}"
        if not (self.low_closed or self.high_closed):
            return f"lie strictly between {self.low:g} and {self.high:g}"
        return f"be {low} and {'<=' if self.high_closed else '<'} {self.high:g}"

    def default_value(self, n: int) -> Any:
        """The default as the gains hold it: an array of n per joint, else a float."""
        assert self.default is not None
        return np.full(n, self.default) if self.per_joint else self.default

    def interval(self) -> str:
        """The range as the header's comments write it: > 0, in (1, 2), in [0, 10]."""
        if math.isinf(self.high):
            return f"{'>=' if self.low_closed else '>'} {self.low:g}"
        left, right = "[" if self.low_closed else "(", "]" if self.high_closed else ")"
        return f"in {left}{self.low:g}, {self.high:g}{right}"


# Shared by every torque law: how fast the offset that makes a switch bumpless decays.
BLEND_TIME = Gain("blend_time", "s", "a switch into a torque law starts from the applied "
                  "torque and reaches the law's own in this time constant; 0: at once",
                  default=0.05, low=0.0, high=10.0, low_closed=True, high_closed=True,
                  per_joint=False)

# Shared by every law set: the approach (docs/design.md, "Start and recovery"). The controller
# tracks the reference plus an offset that starts at the measured error (at the first sample
# after init or reset, after a saturated sample, while a law that tracks nothing runs) and
# decays with a triple pole at approach_rate, slowed where needed so that the offset's own
# position term moves no joint faster than approach_speed.
APPROACH_RATE = Gain("approach_rate", "1/s", "triple pole of the approach from the measured "
                     "state to the reference (time to 1 % of a position offset: 8.4 / rate)",
                     default=12.0, low=0.0, high=1.0e4, high_closed=True, per_joint=False)
APPROACH_SPEED = Gain("approach_speed", "rad/s (m/s prismatic)", "fastest approach a position "
                      "offset may command (the approach's rate is lowered to keep to it)",
                      default=1.0, low=0.0, high=1.0e3, high_closed=True)
APPROACH = (APPROACH_RATE, APPROACH_SPEED)

# The estimator's gains every law shares (the model file's sample_time, lowpass_cutoff_hz and
# lowpass_damping), each range one where the step's arithmetic stays finite in both
# precisions: the second difference divides by td^2, which overflows float below 5.4e-20 s
# (every step ERR_NUMERIC, then ERR_TIMEOUT), and the filter's 1 + 2 zeta wc td / 2 overflows
# at a huge damping. 1 us is below any drive's sample period; 10 s is fault_timeout's bound.
# The cutoff is further held below the Nyquist frequency 1/(2 td) (a product of two).
SAMPLE_TIME = Gain("td", "s", "sampling period = TDE delay", low=1e-6, low_closed=True,
                   high=10.0, high_closed=True, per_joint=False)
LOWPASS_HZ = Gain("lowpass_hz", "Hz", "low-pass cutoff, below 1/(2 td)", per_joint=False)
LOWPASS_ZETA = Gain("lowpass_zeta", "", "low-pass damping ratio", high=100.0,
                    high_closed=True, per_joint=False)
ESTIMATOR_GAINS = (SAMPLE_TIME, LOWPASS_HZ, LOWPASS_ZETA)


@dataclass(frozen=True)
class SharedField:
    """A field of the gains struct that is no law's gain: the drives' limits, the estimator's
    and the dispatch's settings."""

    name: str
    ctype: str  # "real" or "int"
    per_joint: bool
    doc: str


# In struct order, after the laws' gains (codegen/c/layout.py lays them out).
SHARED_FIELDS: tuple[SharedField, ...] = (
    SharedField("tau_max", "real", True, "torque limits, N m, (0, drive limit of the model]"),
    SharedField("td", "real", False, f"sampling period = TDE delay, s, {SAMPLE_TIME.interval()}"),
    SharedField("lowpass_hz", "real", False, "low-pass cutoff, Hz, 0 < lowpass_hz < 1/(2 td)"),
    SharedField("lowpass_zeta", "real", False,
                f"low-pass damping ratio, {LOWPASS_ZETA.interval()}"),
    SharedField("estimator", "int", False, "ROBOT_ESTIMATOR_*"),
    SharedField("law", "int", False, "ROBOT_LAW_*, may change at any sample"),
    SharedField("max_missed", "int", False, "refused samples in a row before ERR_TIMEOUT, >= 0"),
)

# Status codes of init/reset/set_gains/step: name -> (value, meaning). Non-negative: a torque
# was computed. Negative: the call was refused.
STATUS: dict[str, tuple[int, str]] = {
    "OK": (0, "a torque was computed"),
    "SATURATED": (1, "a torque hit its limit; U and the TDE follow the applied torque"),
    "ERR_NONFINITE": (-1, "a non-finite input: the last valid torque is written, the sample is "
                          "counted in missed, nothing else changes"),
    "ERR_NOT_INITIALIZED": (-2, "the state was never initialised or is corrupted (MAGIC): zero "
                                "torque"),
    "ERR_BAD_GAINS": (-3, "gains out of range (at init/set_gains, or found so in the state by "
                          "step: zero torque)"),
    "ERR_NULL": (-4, "a required pointer is NULL (zero torque where tau is given)"),
    "ERR_NUMERIC": (-5, "finite inputs, but the law produced a non-finite value: handled like "
                        "ERR_NONFINITE (last torque, counted in missed)"),
    "ERR_TIMEOUT": (-6, "more than gains.max_missed samples refused in a row: zero torque, "
                        "latched until init or reset"),
    "ERR_BUSY": (-7, "step ran while set_gains was writing the gains of its state (it preempted "
                     "it): no gain is read, the last torque is held within the drives' limits "
                     "and the sample counted in missed"),
}
OK = STATUS["OK"][0]
SATURATED = STATUS["SATURATED"][0]
ERR_NONFINITE = STATUS["ERR_NONFINITE"][0]
ERR_NUMERIC = STATUS["ERR_NUMERIC"][0]
ERR_TIMEOUT = STATUS["ERR_TIMEOUT"][0]


def refused(status: int | np.ndarray) -> bool | np.ndarray:
    """Whether a returned status refused the call (no torque was computed)."""
    return status < 0


ESTIMATORS: dict[str, tuple[int, str]] = {
    "backward": (0, "backward differences (the paper)"),
    "lowpass": (1, "second-order low-pass differentiator"),
}


# state.anchor: whether the next sample anchors the approach, and why. init and reset know no
# position one period before their q0 (firmware may call step with that very sample): the first
# sample differences no velocity and the second no acceleration (from positions alone; with a
# measured velocity the first is the second), the TDE reads neither, and each anchors.
ANCHORS: dict[str, tuple[int, str]] = {
    "none": (0, "the approach decays"),
    "now": (1, "the next sample anchors it"),
    "first": (2, "the first after init/reset: anchors, no differences"),
    "second": (3, "the second: anchors, no acceleration"),
}
ANCHOR_NONE, ANCHOR_NOW, ANCHOR_FIRST, ANCHOR_SECOND = (ANCHORS[k][0] for k in ANCHORS)


def estimators_text() -> str:
    """The codes in words, as a variable's description says them: "0: backward ..., 1: ..."."""
    return ", ".join(f"{code}: {doc}" for code, doc in ESTIMATORS.values())


# The controller's functions (besides one per kernel); in the float build each symbol carries
# SYMBOL_SUFFIX["float"], the ABI guard of the header.
FUNCTIONS = ("default_gains", "init", "reset", "set_gains", "step")
SYMBOL_SUFFIX = {"double": "", "float": "_f"}

MAGIC = 0x534D4347  # "SMCG"; fits the 32 bits an unsigned long has everywhere
MAGIC_BUSY = MAGIC ^ 0xFFFFFFFF  # state.magic while set_gains writes the gains

# Names no law's gain may take: the shared fields, the shared gains, and the names the
# controller's C gives its own type and macros (real, N, R).
RESERVED = frozenset({f.name for f in SHARED_FIELDS}
                     | {g.name for g in (BLEND_TIME, *APPROACH, *ESTIMATOR_GAINS)}
                     | {"real", "N", "R"})
