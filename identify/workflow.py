"""The steps behind `smcgen excite` and `smcgen identify`, for the command line and the API."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from smcgen.derive.errors import ModelError
from smcgen.derive.parameters import nominal_theta
from smcgen.derive.regressor import Regressor, full_parameters
from smcgen.derive.robot import RobotModel

from .base import BaseParameters, base_parameters
from .data import Recording, Samples, filtered_samples, read_recording
from .estimate import CONDITION_LIMIT, Estimate, identify, typical_length
from .excitation import FourierTrajectory, optimise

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


def excite(model: RobotModel, harmonics: int = 5, period: float = 10.0, periods: int = 2,
           iterations: int = 40, seed: int = 0) -> Excitation:
    reg = Regressor(model)
    base = base_parameters(model, reg)
    traj, c0, c1 = optimise(model, base, reg, prior_parameters(model),
                            harmonics=harmonics, period=period, periods=periods,
                            iterations=iterations, seed=seed)
    if not c1 < CONDITION_LIMIT:  # identify would refuse what it records: say so now
        raise ModelError(model.path, "(excitation)", f"the best trajectory found has a "
                         f"condition number of {c1:.3g}, above the {CONDITION_LIMIT:g} that "
                         f"identify accepts; it barely excites {least_excited(base, reg, traj)}"
                         " (try more --harmonics, --iterations or a longer --period; a joint "
                         "whose limits or drive leave it no room to move cannot be excited)"
                         + _residue_hint(base))
    return Excitation(traj, c0, c1)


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

    def explained(self) -> np.ndarray:
        """Per joint, the share of the measured effort's variance the identified model
        explains, 1 - var(residual) / var(effort) on the identification rows. Good data read
        0.97 or more on ETS-MARSE; negated, swapped, time-reversed or constant torques leave a
        joint at 0.46 or below (the model is still physically consistent, and meaningless)."""
        s = self.samples
        Y = self.regressor(s.q, s.qd, s.qdd, self.smoothing)
        spread = s.tau.var(axis=0)
        left = (s.tau - Y @ self.estimate.theta).var(axis=0)
        return np.where(spread > 0, 1.0 - left / np.where(spread > 0, spread, 1.0), -np.inf)

    def residual_rms(self, theta: np.ndarray) -> np.ndarray:
        """Per joint RMS of measured minus predicted efforts on the identification rows."""
        s = self.samples
        Y = self.regressor(s.q, s.qd, s.qdd, self.smoothing)
        return np.sqrt(np.mean((s.tau - Y @ theta) ** 2, axis=0))


def check_excitation(rec: Recording, samples: Samples, model: RobotModel) -> None:
    span = samples.q.max(axis=0) - samples.q.min(axis=0)
    still = [j.name for j, s in zip(model.joints, span, strict=True) if s < MIN_RANGE]
    if still:
        raise ModelError(rec.path, f"q_{still[0]}", f"not exciting: {', '.join(still)} "
                         f"{'moves' if len(still) == 1 else 'move'} less than {MIN_RANGE:g} "
                         "over the recording, so their parameters cannot be identified (record "
                         "an excitation trajectory: smcgen excite)")


def identify_file(model: RobotModel, data: str | Path, cutoff_hz: float = 10.0,
                  torque_constant: np.ndarray | None = None, smoothing: float = 0.0,
                  max_condition: float = CONDITION_LIMIT,
                  base: BaseParameters | None = None) -> Identification:
    """Read, check, filter and identify (identify/data.py, identify/estimate.py)."""
    reg = Regressor(model)
    base = base or base_parameters(model, reg)
    rec = read_recording(data, model, torque_constant)
    samples = filtered_samples(rec, cutoff_hz)
    check_excitation(rec, samples, model)
    rows_needed = 5 * base.size
    if samples.q.shape[0] * model.n < rows_needed:
        raise ModelError(rec.path, "t", f"too short: {samples.q.shape[0]} usable samples x "
                         f"{model.n} joints after filtering, at least {rows_needed} equations "
                         f"wanted for {base.size} base parameters (record longer)")
    try:
        est = identify(samples, reg, base, prior_parameters(model), typical_length(model),
                       smoothing, max_condition)
    except ArithmeticError as exc:  # rank deficient data, or a degenerate consistency problem
        raise ModelError(rec.path, "(data)", f"cannot identify from these data: {exc} (record "
                         "an excitation trajectory: smcgen excite)") from None
    if not est.condition < max_condition:
        raise ModelError(rec.path, "(data)", f"not exciting enough: the scaled regressor's "
                         f"condition number is {est.condition:.3g} (limit {max_condition:g}); "
                         "some base parameters are barely seen in this motion (record an "
                         "excitation trajectory: smcgen excite)")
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
