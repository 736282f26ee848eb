"""The steps behind `smcgen excite` and `smcgen identify`, for the command line and the API."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from smcgen.derive.errors import ModelError
from smcgen.derive.model import RobotModel
from smcgen.derive.regressor import Regressor, full_parameters
from smcgen.simulate.world import nominal_theta

from .base import BaseParameters, base_parameters
from .data import Recording, Samples, filtered_samples, read_recording
from .estimate import CONDITION_LIMIT, Estimate, identify, typical_length
from .excitation import FourierTrajectory, optimise

MIN_RANGE = 0.02  # rad (m): a joint moving less than this excites nothing


def prior_parameters(model: RobotModel) -> np.ndarray:
    """The model file's own full parameters (13 per joint, derive/regressor.py)."""
    return full_parameters(nominal_theta(model), np.array([j.viscous for j in model.joints]),
                           np.array([j.coulomb for j in model.joints]))


@dataclass(frozen=True)
class Excitation:
    trajectory: FourierTrajectory
    condition_start: float
    condition: float


def excite(model: RobotModel, harmonics: int = 5, period: float = 10.0, periods: int = 2,
           iterations: int = 40, seed: int = 0) -> Excitation:
    reg = Regressor(model)
    traj, c0, c1 = optimise(model, base_parameters(model, reg), reg, prior_parameters(model),
                            harmonics=harmonics, period=period, periods=periods,
                            iterations=iterations, seed=seed)
    if not c1 < CONDITION_LIMIT:  # identify would refuse what it records: say so now
        raise ModelError(model.path, "(excitation)", f"the best trajectory found has a "
                         f"condition number of {c1:.3g}, above the {CONDITION_LIMIT:g} that "
                         "identify accepts: some base parameters barely act in it (try more "
                         "--harmonics, --iterations or a longer --period; a joint whose limits "
                         "or drive leave it no room to move cannot be excited)")
    return Excitation(traj, c0, c1)


@dataclass(frozen=True)
class Identification:
    model: RobotModel
    recording: Recording
    samples: Samples
    estimate: Estimate
    regressor: Regressor
    smoothing: float  # the Coulomb column's form (derive/regressor.py), as identified with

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
