"""The steps behind `smcgen excite` and `smcgen identify`, for the command line and the API."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
from smcgen.derive.errors import ModelError
from smcgen.derive.parameters import nominal_theta
from smcgen.derive.regressor import Regressor, full_parameters
from smcgen.derive.robot import RobotModel

from .base import BaseParameters, base_parameters
from .data import DEFAULT_CUTOFF_HZ, Recording, Samples, filtered_samples, read_recording
from .estimate import WELL_CONDITIONED, Estimate, identify, typical_length
from .excitation import FourierTrajectory, optimise

# Efforts more than this factor above or below what the prior model predicts along the same
# motion are in another unit or through a wrong torque constant: a payload or a prior's
# masses off by 40 % moves the ratio by a factor of about 2.
PRIOR_SCALE = 10.0
# Efforts no rigid body explains are noise only when they are small: ETS-MARSE's wrists, at
# 4-5 % of their drive limits, are; an RMS of 40 % is a column of another joint's.
NOISE_SHARE = 0.1
MIN_RANGE = 0.02  # rad (m): a joint moving less than this excites nothing
MIN_EXPLAINED = 0.5  # of a joint's effort variance: below, the data do not support the model


def prior_parameters(model: RobotModel) -> np.ndarray:
    """The model file's own full parameters (13 per joint, derive/regressor.py)."""
    return full_parameters(nominal_theta(model), model.viscous,
                           model.coulomb)


@dataclass(frozen=True)
class Excitation:
    trajectory: FourierTrajectory
    condition_start: float
    condition: float
    weak: str = ""  # above WELL_CONDITIONED: the base parameters its weakest direction holds


def excite(model: RobotModel, harmonics: int = 5, period: float = 10.0, periods: int = 2,
           iterations: int = 40, seed: int = 0) -> Excitation:
    from .base import joint_ranges
    from .excitation import POSITION_MARGIN

    lo, hi = joint_ranges(model)
    room = (1 - 2 * POSITION_MARGIN) * (hi - lo)
    for joint, r in zip(model.joints, room, strict=True):
        if r < MIN_RANGE:  # identify would refuse what it records: say so now
            raise ModelError(model.path, f"joints.{joint.name}.position_limits", f"the range "
                             f"leaves the joint {r:.3g} {joint.motion.position_unit} to move "
                             f"inside its {POSITION_MARGIN:.0%} margins, less than the "
                             f"{MIN_RANGE:g} identify needs to see its parameters: it cannot be "
                             "excited")
    reg = Regressor(model)
    base = base_parameters(model, reg)
    traj, c0, c1 = optimise(model, base, reg, prior_parameters(model),
                            harmonics=harmonics, period=period, periods=periods,
                            iterations=iterations, seed=seed)
    weak = (least_excited(base, reg, traj) + _residue_hint(base)
            if not c1 < WELL_CONDITIONED else "")
    return Excitation(traj, c0, c1, weak)


def _residue_hint(base: BaseParameters) -> str:
    """Where the base set regroups with coefficients of 1e-9..1e-4 (a URDF's rpy="1.5708" is
    3.7e-6 rad from pi/2, which makes structurally equal columns barely different), say so:
    that is the model's geometry, not the motion."""
    k = np.abs(base.K[base.K != 0])
    tiny = k[(k > 1e-9) & (k < 1e-4)]
    if not tiny.size:
        return ""
    return (f"; {tiny.size} regrouping coefficients lie between 1e-9 and 1e-4 (smallest "
            f"{tiny.min():.2g}): angles a rounding away from a multiple of pi/2, as a URDF's "
            "1.5708, make parameters barely distinct; write those angles exactly (\"pi/2\") "
            "in the model file")


def least_excited(base: BaseParameters, reg: Regressor, traj: FourierTrajectory,
                  samples: int = 400, terms: int = 3) -> str:
    """The base parameters the trajectory's weakest direction is made of: the largest
    components of the right singular vector of the smallest singular value of the
    column-normalised base regressor along the trajectory."""
    t = np.linspace(0.0, traj.duration, samples)
    q, qd, qdd, _ = traj.evaluate(t)
    W = base.columns(reg(q, qd, qdd)).reshape(-1, base.size)
    norms = np.linalg.norm(W, axis=0)
    _, _, vt = np.linalg.svd(W / np.where(norms > 0, norms, 1.0), full_matrices=False)
    weak = vt[-1]
    names = base.expressions()
    top = np.argsort(-np.abs(weak))[:terms]
    return "; ".join(names[k] for k in top)  # whole: a cut expression names nothing


@dataclass(frozen=True)
class Identification:
    model: RobotModel
    recording: Recording
    samples: Samples
    estimate: Estimate
    regressor: Regressor
    smoothing: float  # the Coulomb column's form (derive/regressor.py), as identified with

    @cached_property
    def rows(self) -> np.ndarray:
        """The full regressor of the identification rows, with the Coulomb form identified
        with (built once: explained, doubts and residual_rms all read it)."""
        return self.samples.regressor(self.regressor, self.smoothing)

    def explained(self, least_squares: bool = False) -> np.ndarray:
        """Per joint, the share of the measured effort's variance the identified model
        explains, 1 - var(residual) / var(effort) on the identification rows (or, with
        `least_squares`, the unconstrained fit of the base parameters explains). Good data read
        0.97 or more on ETS-MARSE; negated, swapped, time-reversed or constant torques leave a
        joint at 0.46 or below (the model is still physically consistent, and meaningless)."""
        s, est, Y = self.samples, self.estimate, self.rows
        fit = est.base.columns(Y) @ est.beta if least_squares else Y @ est.theta
        spread = s.tau.var(axis=0)
        left = (s.tau - fit).var(axis=0)
        return np.where(spread > 0, 1.0 - left / np.where(spread > 0, spread, 1.0), -np.inf)

    def doubts(self) -> list[tuple[str, str]]:
        """("warning" or "note", text) per joint whose efforts the identified model explains
        less than MIN_EXPLAINED of, or whose efforts are of another size than the prior model
        predicts along the same motion (PRIOR_SCALE: a unit or a torque constant, which a
        consistent body of scaled masses fits as well). Where the unconstrained fit explains
        them (it can fit negated or swapped columns; no real body can), the data contradict
        the physics: a warning. Where no rigid-body fit explains them either, noise or a
        disturbance the model has no term for dominates that joint's (small) efforts, and
        its parameters lean on the prior: a note."""
        out = []
        s = self.samples
        rms = np.sqrt(np.mean(s.tau**2, axis=0))
        prior = self.rows @ self.estimate.prior
        for k, (j, share, ls, r) in enumerate(zip(self.model.joints, self.explained(),
                                                  self.explained(least_squares=True), rms,
                                                  strict=True)):
            ratio, corr = _against_prior(s.tau[:, k], prior[:, k])
            # above the default cutoff the prior's prediction carries the acceleration's noise,
            # so efforts far below it say more about the cutoff than about a unit
            noisy = s.cutoff_hz > DEFAULT_CUTOFF_HZ and ratio < 1 / PRIOR_SCALE
            sized = noisy or 1 / PRIOR_SCALE <= ratio <= PRIOR_SCALE
            if share >= MIN_EXPLAINED and sized:
                continue
            said = f"{max(round(share * 100), -999) if np.isfinite(share) else -999:d} %"
            if not sized:
                out.append(("warning", f"joint {j.name}: the efforts are {ratio:.2g} times what "
                            "the prior model predicts along this motion (the model written "
                            f"explains {said} of them, with a body scaled to match): are they "
                            "in another unit, or is the torque constant wrong?"))
            elif np.isfinite(share) and not ls >= MIN_EXPLAINED and r < NOISE_SHARE * j.tau_max:
                out.append(("note", f"joint {j.name}: no rigid-body fit explains more than "
                            f"{max(ls, 0.0) * 100:.0f} % of this joint's effort variance (RMS "
                            f"{r:.3g} {j.motion.effort_unit}, {r / j.tau_max:.1%} of its drive "
                            "limit): noise or a disturbance the model has no term for "
                            "dominates it, so its parameters lean on the prior"))
            else:
                cause = (f"the efforts run against what the prior model predicts along this "
                         f"motion (correlation {corr:.2f}): is the column negated?"
                         if corr < -0.5 else _other_cause(s.cutoff_hz))
                out.append(("warning", f"joint {j.name}: the identified model explains {said} "
                            f"of this joint's effort variance (at least "
                            f"{MIN_EXPLAINED * 100:.0f} % expected): the data do not support "
                            f"the model; {cause}"))
        return out

    def residual_rms(self, theta: np.ndarray) -> np.ndarray:
        """Per joint RMS of measured minus predicted efforts on the identification rows."""
        return np.sqrt(np.mean((self.samples.tau - self.rows @ theta) ** 2, axis=0))


def _against_prior(tau: np.ndarray, prior: np.ndarray) -> tuple[float, float]:
    """A joint's measured efforts against the prior model's along the same motion: the ratio
    of their RMS (1 where the prior predicts nothing, so no unit is blamed) and their
    correlation (NaN where either is constant)."""
    size = float(np.sqrt(np.mean(prior**2)))
    ratio = float(np.sqrt(np.mean(tau**2))) / size if size > 0 else math.nan
    spread = float(np.std(tau) * np.std(prior))
    corr = float(np.mean((tau - tau.mean()) * (prior - prior.mean())) / spread) \
        if spread > 0 else math.nan
    return (ratio if math.isfinite(ratio) else 1.0), corr


def _other_cause(cutoff_hz: float) -> str:
    if cutoff_hz > DEFAULT_CUTOFF_HZ:
        return (f"at --cutoff {cutoff_hz:g} Hz the acceleration, differentiated twice from the "
                "positions, carries their quantisation amplified by the square of the cutoff "
                f"(the default {DEFAULT_CUTOFF_HZ:g} Hz keeps the motion, not the noise)")
    return "are columns swapped, negated or mis-scaled, or the efforts constant?"


def check_excitation(rec: Recording, samples: Samples, model: RobotModel) -> None:
    span = samples.q.max(axis=0) - samples.q.min(axis=0)
    still = [j.name for j, s in zip(model.joints, span, strict=True) if s < MIN_RANGE]
    if still:
        raise ModelError(rec.path, f"q_{still[0]}", f"not exciting: {', '.join(still)} "
                         f"{'moves' if len(still) == 1 else 'move'} less than {MIN_RANGE:g} "
                         "over the recording, so their parameters cannot be identified (record "
                         "an excitation trajectory: smcgen excite)")


def identify_file(model: RobotModel, data: str | Path,
                  cutoff_hz: float = DEFAULT_CUTOFF_HZ,
                  torque_constant: np.ndarray | None = None, smoothing: float = 0.0,
                  base: BaseParameters | None = None) -> Identification:
    """Read, check, filter and identify (identify/data.py, identify/estimate.py)."""
    reg = Regressor(model)
    base = base or base_parameters(model, reg)
    rec = read_recording(data, model, torque_constant)
    samples = filtered_samples(rec, cutoff_hz, smoothing=smoothing)
    check_excitation(rec, samples, model)
    rows_needed = 5 * base.size
    if samples.q.shape[0] * model.n < rows_needed:
        raise ModelError(rec.path, "t", f"too short: {samples.q.shape[0]} usable samples x "
                         f"{model.n} joints after filtering, at least {rows_needed} equations "
                         f"wanted for {base.size} base parameters (record longer)")
    try:
        est = identify(samples, reg, base, prior_parameters(model), typical_length(model),
                       smoothing)
    except ArithmeticError as exc:  # rank deficient data, or a degenerate consistency problem
        raise ModelError(rec.path, "(data)", f"cannot identify from these data: {exc} (record "
                         "an excitation trajectory: smcgen excite)") from None
    return Identification(model, rec, samples, est, reg, smoothing)


def parse_torque_constant(text: str | None, model: RobotModel) -> np.ndarray | None:
    if text is None:
        return None
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise ModelError("--torque-constant", "(option)", f"'{text}' is not a number or a "
                         "comma-separated list of numbers") from None
    if len(values) == 1:
        values = values * model.n
    if len(values) != model.n or not all(np.isfinite(v) and v > 0 for v in values):
        raise ModelError("--torque-constant", "(option)", f"expected one positive value or "
                         f"{model.n} (one per joint), got '{text}'")
    return np.array(values)


def base_table(ident: Identification, true: np.ndarray | None = None) -> list[dict]:
    """One row per base parameter: expression, prior, identified (WLS), std, consistent, true."""
    est = ident.estimate
    prior = est.base.project(est.prior)
    cons = est.beta_consistent
    tru = est.base.project(true) if true is not None else None
    rows = []
    for k, expr in enumerate(est.base.expressions()):
        row = {"beta": expr, "prior": float(prior[k]), "wls": float(est.beta[k]),
               "std": float(est.beta_std[k]), "identified": float(cons[k])}
        if tru is not None:
            row["true"] = float(tru[k])
        rows.append(row)
    return rows
