"""Recorded data for identification: reading, checking, and zero-phase filtered differentiation.

The file is a CSV with one header row: `t`, then `q_<joint>` for every joint of the model and
either `tau_<joint>` (joint efforts) or `current_<joint>` (motor currents, with a torque
constant) for every joint. A column may name its unit in brackets, `q_elbow_flexion [deg]`:
positions rad | deg (revolute), m | mm (prismatic); efforts N m | N; currents A. Time in s.

Every problem is one `ModelError` naming the file, the column or row, and the reason: wrong or
missing columns, a row of another length, text where a number goes, NaN or infinite values,
time not increasing or not uniformly sampled, too few samples for the number of base
parameters, and positions or efforts whose size says the unit is not the stated one (degrees
read as radians, currents read as torques).

Differentiation (Gautier's parallel filtering): positions pass a Butterworth low-pass forward
and backward (zero phase, `scipy.signal.sosfiltfilt`), velocities and accelerations are central
differences of the filtered positions, and the efforts pass the same filter so that both sides
of tau = Y theta see the same distortion; the filter's edges are dropped and the rest decimated
to four samples per cutoff period (neighbouring rows carry no new information).
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from smcgen.derive.errors import ModelError
from smcgen.derive.files import MAX_CSV_BYTES, read_text
from smcgen.derive.regressor import Regressor, coulomb_column
from smcgen.derive.robot import RobotModel

POSITION_UNITS = {"rad": 1.0, "deg": math.pi / 180, "m": 1.0, "mm": 1e-3}
_SPOKEN = {"deg": "degrees"}
EFFORT_UNITS = {"N m": 1.0, "Nm": 1.0, "N": 1.0}
CURRENT_UNITS = {"A": 1.0}


@dataclass(frozen=True)
class Recording:
    """Samples as recorded (SI units), before filtering."""

    path: str
    t: np.ndarray  # (N,)
    q: np.ndarray  # (N, n)
    tau: np.ndarray  # (N, n)

    @property
    def sample_time(self) -> float:
        return float((self.t[-1] - self.t[0]) / (self.t.size - 1))


# The low-pass before differentiation: well above an excitation's harmonics (a few Hz), well
# below where twice-differentiated encoder quantisation dominates the acceleration.
DEFAULT_CUTOFF_HZ = 10.0


@dataclass(frozen=True)
class Samples:
    """Filtered, differentiated and decimated samples: the rows of the regression."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray
    coulomb: np.ndarray  # the Coulomb columns, filtered as the efforts were (filtered_samples)
    cutoff_hz: float = DEFAULT_CUTOFF_HZ  # the low-pass they were filtered with

    def regressor(self, reg: Regressor, smoothing: float = 0.0) -> np.ndarray:
        """The full regressor (N, n, 13 n) of these rows."""
        return reg(self.q, self.qd, self.qdd, smoothing, coulomb=self.coulomb)


def _split_unit(header: str) -> tuple[str, str | None]:
    name = header.strip()
    if name.endswith("]") and "[" in name:
        base, unit = name[:-1].split("[", 1)
        return base.strip(), unit.strip()
    return name, None

# Rows of one recording: 1000 s at 2 kHz. Parsed row by row into one array (a list of rows of
# strings took 3.7 GB for 10 million rows and ended in MemoryError).
MAX_RECORDING_ROWS = 2_000_000
TINY_EFFORT = 1e-9  # of the drive limit: a column this small is in another unit or scale


def read_recording(path: str | Path, model: RobotModel,
                   torque_constant: np.ndarray | None = None) -> Recording:
    """The CSV at `path`, checked against `model` (see the module docstring)."""
    file = str(path)
    text = read_text(file, MAX_CSV_BYTES, "a recording")
    lines = text.count("\n") + 1
    if lines - 1 > MAX_RECORDING_ROWS:
        raise ModelError(file, "(rows)", f"{lines - 1:,} rows: at most {MAX_RECORDING_ROWS:,} "
                         "(1000 s at 2 kHz) are identified at once; cut or decimate the "
                         "recording")
    rows = csv.reader(line for line in io.StringIO(text) if line.strip())
    first = next(rows, None)
    if first is None:
        raise ModelError(file, "(file)", "empty")
    header = [_split_unit(h) for h in first]
    names = [h for h, _ in header]
    joints = [j.name for j in model.joints]
    kind = "current" if any(h.startswith("current_") for h in names) else "tau"
    expected = ["t", *(f"q_{j}" for j in joints), *(f"{kind}_{j}" for j in joints)]
    missing = [c for c in expected if c not in names]
    extra = [c for c in names if c not in expected]
    if missing or extra or len(names) != len(expected):
        problem = []
        if missing:
            problem.append(f"missing {', '.join(missing[:4])}{' ...' if len(missing) > 4 else ''}")
        if extra:
            problem.append(f"unexpected {', '.join(extra[:4])}{' ...' if len(extra) > 4 else ''}")
        if len(set(names)) != len(names):
            problem.append("a column appears twice")
        raise ModelError(file, "header", f"expected {len(expected)} columns (t, q_<joint> and "
                         f"{kind}_<joint> for the {len(joints)} joints), found {len(names)}: "
                         + "; ".join(problem))
    if kind == "current" and torque_constant is None:
        raise ModelError(file, "header", "the file has currents: pass --torque-constant "
                         "(N m per A at the joint, one value or one per joint)")
    data = np.empty((lines, len(names)))  # at most one row per line: trimmed below
    count = 0
    for r, row in enumerate(rows, start=2):
        if len(row) != len(names):
            raise ModelError(file, f"row {r}", f"{len(row)} fields, the header has {len(names)}")
        for c, cell in enumerate(row):
            try:
                data[count, c] = float(cell)
            except ValueError:
                raise ModelError(file, f"row {r}, {names[c]}",
                                 f"'{cell.strip()[:20]}' is not a number") from None
        count += 1
    data = data[:count]
    bad = np.argwhere(~np.isfinite(data))
    if bad.size:
        r, c = bad[0]
        raise ModelError(file, f"row {r + 2}, {names[c]}", f"{data[r, c]} (non-finite values in "
                         f"{len(set(bad[:, 0]))} rows: remove or fill the gaps)")
    col = {name: data[:, i] for i, name in enumerate(names)}
    units = dict(header)
    t = col["t"]
    if units.get("t") not in (None, "s"):
        raise ModelError(file, "t", f"unit '{units['t']}': time is in s")
    q = np.empty((t.size, model.n))
    tau = np.empty((t.size, model.n))
    for i, joint in enumerate(model.joints):
        qn, en = f"q_{joint.name}", f"{kind}_{joint.name}"
        accepted = joint.motion.position_units
        unit = units[qn] or accepted[0]
        if unit not in accepted:
            raise ModelError(file, qn, f"unit '{unit}': a {joint.kind} joint's position is in "
                             + " or ".join(accepted))
        q[:, i] = col[qn] * POSITION_UNITS[unit]
        allowed = CURRENT_UNITS if kind == "current" else EFFORT_UNITS
        eu = units[en] or next(iter(allowed))
        if eu not in allowed:
            raise ModelError(file, en, f"unit '{eu}': expected " + " or ".join(allowed))
        tau[:, i] = col[en] * (torque_constant[i] if kind == "current" else 1.0)
    _check_time(file, t)
    _check_sizes(file, model, q, tau, kind)
    return Recording(path=file, t=t, q=q, tau=tau)


def _check_time(file: str, t: np.ndarray) -> None:
    if t.size < 3:
        raise ModelError(file, "t", f"{t.size} samples: too short to differentiate")
    dt = np.diff(t)
    if np.any(dt <= 0):
        k = int(np.flatnonzero(dt <= 0)[0])
        raise ModelError(file, f"row {k + 3}, t", f"time does not increase ({t[k]} then "
                         f"{t[k + 1]})")
    mean = (t[-1] - t[0]) / (t.size - 1)
    if not 1e-6 <= mean <= 10.0:
        raise ModelError(file, "t", f"a sample time of {mean:.3g} s: a recording is sampled "
                         "between 1 us and 10 s (is t in s?)")
    if np.max(np.abs(dt - mean)) > 0.01 * mean:
        k = int(np.argmax(np.abs(dt - mean)))
        raise ModelError(file, f"row {k + 3}, t", f"not uniformly sampled (step {dt[k]:g} s, "
                         f"mean {mean:g} s): resample to a fixed rate first")


def _check_sizes(file: str, model: RobotModel, q: np.ndarray, tau: np.ndarray,
                 kind: str) -> None:
    """Values far beyond the joint's range or drive limit mean the unit is not the stated one."""
    for i, joint in enumerate(model.joints):
        if not np.any(tau[:, i]):
            raise ModelError(file, f"{kind}_{joint.name}", "zero in every row: a joint whose "
                             "drive never acted tells nothing of its parameters (record it "
                             "moving)")
        lo, hi = joint.q_min, joint.q_max
        if np.isfinite(lo) and np.isfinite(hi):
            span = hi - lo
            worst = max(lo - q[:, i].min(), q[:, i].max() - hi)
            if worst > 0.25 * span + 0.05:
                unit, other = joint.motion.position_units[:2]
                qo = q[:, i] * POSITION_UNITS[other]  # the values, were they in `other`
                if max(lo - qo.min(), qo.max() - hi) <= 0.25 * span + 0.05:
                    hint = f"in {_SPOKEN.get(other, other)}? mark the column [{other}]"
                else:  # not a unit: the arm itself went there
                    hint = (f"{worst:.3g} {unit} beyond it: did the controller lose track "
                            "while recording, or is this another joint's column?")
                raise ModelError(file, f"q_{joint.name}", f"values from {q[:, i].min():.4g} to "
                                 f"{q[:, i].max():.4g} {unit}, far outside the joint's range "
                                 f"[{lo:.4g}, {hi:.4g}]: {hint}")
        peak = float(np.abs(tau[:, i]).max())
        what = "currents without the right --torque-constant" if kind == "current" else (
            "in another unit (mN m?)")
        if peak > 5 * joint.tau_max:
            raise ModelError(file, f"{kind}_{joint.name}", f"peak {peak:.4g}, "
                             f"{peak / joint.tau_max:.3g}x the drive limit {joint.tau_max:g}: "
                             f"{what}")
        if peak < TINY_EFFORT * joint.tau_max:  # no drive acts at a billionth of its limit
            raise ModelError(file, f"{kind}_{joint.name}", f"peak {peak:.4g}, "
                             f"{peak / joint.tau_max:.3g} of the drive limit "
                             f"{joint.tau_max:g}: {what.replace('mN m', 'kN m')}")


def filtered_samples(rec: Recording, cutoff_hz: float, order: int = 4,
                     smoothing: float = 0.0) -> Samples:
    """Zero-phase filtered positions, their central differences and the filtered efforts,
    without the filter's edges, decimated to four samples per cutoff period. The Coulomb
    column is filtered as the efforts are (Gautier's parallel filtering): sign (or tanh) of the
    velocity at the full rate, then the same low-pass. Taken from the filtered velocity after
    decimation instead, it is a sharp step where the efforts' Coulomb part is a smoothed one,
    and the fit reads 15 % less friction than the truth (a UR3 shoulder's 6.6 N m as 5.6)."""
    from scipy.signal import butter, sosfiltfilt

    dt = rec.sample_time
    nyquist = 0.5 / dt
    if not 0 < cutoff_hz < nyquist:
        raise ModelError(rec.path, "--cutoff", f"{cutoff_hz:g} Hz: must lie in (0, "
                         f"{nyquist:g}) Hz, below the Nyquist frequency of the data")
    sos = butter(order, cutoff_hz / nyquist, output="sos")
    edge = math.ceil(2.0 / (cutoff_hz * dt))  # two cutoff periods at each end
    if rec.t.size <= 4 * edge:
        raise ModelError(rec.path, "t", f"{rec.t.size} samples ({rec.t[-1] - rec.t[0]:.3g} s): "
                         f"too short for a {cutoff_hz:g} Hz filter (at least {4 * edge + 1})")
    q = sosfiltfilt(sos, rec.q, axis=0)
    tau = sosfiltfilt(sos, rec.tau, axis=0)
    qd = np.gradient(q, dt, axis=0)
    qdd = np.gradient(qd, dt, axis=0)
    coulomb = sosfiltfilt(sos, coulomb_column(qd, smoothing), axis=0)
    step = max(1, int(1.0 / (4 * cutoff_hz * dt)))
    keep = slice(edge, rec.t.size - edge, step)
    return Samples(q=q[keep], qd=qd[keep], qdd=qdd[keep], tau=tau[keep],
                   coulomb=coulomb[keep], cutoff_hz=cutoff_hz)
