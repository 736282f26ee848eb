"""Identification with the loop closed in simulation: excite, record, identify, regenerate, compare.

On a robot's scenario (ETS-MARSE: the perturbed exoskeleton with case 1's wearer attached):

1. `excite` an optimised Fourier trajectory and `record` it on case 1's world with the bench's
   servo (identify/record.py; encoder positions and applied torques, as a bench would log them);
2. `identify` from that file (Coulomb friction in the world's tanh form) and write the model;
3. regenerate the controller from the identified model;
4. compare (a) identified and prior base parameters with the world's true ones, (b) the torque
   each model predicts on held-out motion (the scenario's exercise, recorded on case 1's world
   and on case 2's, whose wearer the data never saw), and (c) Table 3 with the controllers of
   the prior and of the identified model, in the same worlds.

Every file is written to one folder: trajectory, data, identified model, generated code.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from smcgen.codegen.generate import generate
from smcgen.derive.regressor import full_parameters
from smcgen.derive.robot import RobotModel
from smcgen.fileio.folder import write
from smcgen.simulate.comparison import run_comparison
from smcgen.simulate.scenario import load_scenario

from .data import DEFAULT_CUTOFF_HZ, filtered_samples, read_recording
from .excitation import write_trajectory
from .model_file import write_identified
from .record import record, write_recording
from .workflow import Identification, base_table, excite, identify_file, prior_parameters


@dataclass
class Study:
    model: RobotModel
    identified: RobotModel
    folder: Path
    ident: Identification
    true: np.ndarray
    conditions: tuple[float, float]
    prediction: list[dict[str, Any]]
    table3: list[dict[str, Any]]

    def to_json(self) -> dict[str, Any]:
        return {"model": self.model.name, "identified": str(self.identified.path),
                "condition": {"excitation_start": self.conditions[0],
                              "excitation": self.conditions[1],
                              "data": self.ident.estimate.condition},
                "base": base_table(self.ident, self.true), "prediction": self.prediction,
                "table3": self.table3}


def run_study(model: RobotModel, folder: Path, harmonics: int = 5, period: float = 10.0,
              periods: int = 2, iterations: int = 40, duration: float | None = None,
              progress: Callable[[str], None] | None = None, seed: int = 0) -> Study:
    say = progress or (lambda _m: None)
    folder.mkdir(parents=True, exist_ok=True)
    scenario = load_scenario(model)
    first = scenario.cases[0].number
    prior_code = folder / "generated" / model.name  # the prior's controller, freshly generated
    write(generate(model).files, prior_code, model.name)
    say("optimising the excitation")
    ex = excite(model, harmonics=harmonics, period=period, periods=periods,
                iterations=iterations, seed=seed)
    traj_file, data_file = folder / "excitation.csv", folder / "data.csv"
    write_trajectory(ex.trajectory, model.controller.sample_time, traj_file)
    say("recording it on the simulated robot")
    run, world = record(model, ex.trajectory, case=first, generated=prior_code)
    write_recording(run, model, data_file)
    say("identifying")
    ident = identify_file(model, data_file, smoothing=world.coulomb_smoothing)
    name = f"{model.name}_identified"
    identified = write_identified(model, ident.estimate, str(data_file),
                                  folder / f"{name}.toml", name)
    say("regenerating")
    generated = folder / "generated" / name
    write(generate(identified).files, generated, name)
    true = full_parameters(world.theta, world.viscous, world.coulomb)
    prior = prior_parameters(model)
    say("predicting held-out torques")
    prediction = []
    for case in scenario.cases:
        held, held_world = record(model, scenario.exercise, case=case.number,
                                  duration=duration, generated=prior_code)
        held_file = folder / f"held_out_case{case.number}.csv"
        write_recording(held, model, held_file)
        s = filtered_samples(read_recording(held_file, model), DEFAULT_CUTOFF_HZ,
                             smoothing=ident.smoothing)
        Y = s.regressor(ident.regressor, ident.smoothing)  # once for the three models
        truth = full_parameters(held_world.theta, held_world.viscous, held_world.coulomb)
        rms = float(np.sqrt(np.mean(s.tau**2)))
        row = {"case": case.number, "rms_tau_nm": rms}
        for label, th in (("prior", prior), ("identified", ident.estimate.theta),
                          ("true", truth)):
            row[label] = float(np.sqrt(np.mean((s.tau - Y @ th) ** 2)))
        # against the hidden truth itself, not the measured efforts: free of the encoder's
        # noise and the disturbance, which no model predicts
        row["model_error"] = {label: float(np.sqrt(np.mean((Y @ (th - truth)) ** 2)))
                              for label, th in (("prior", prior),
                                                ("identified", ident.estimate.theta))}
        prediction.append(row)
    say("Table 3 with both models")
    table3 = []
    before = run_comparison(model, plant="c", duration=duration, scenario=scenario,
                            generated=prior_code)
    after = run_comparison(model, plant="c", duration=duration, scenario=scenario,
                           controller_model=identified, generated=generated)
    by_after = {(r.subject, r.controller): r.metrics() for r in after.runs}
    for r in before.runs:
        m, a = r.metrics(), by_after[(r.subject, r.controller)]
        table3.append({"case": r.subject, "controller": r.controller,
                       "rms_error_deg": {"prior": m["rms_error_deg"],
                                         "identified": a["rms_error_deg"]},
                       "rms_torque_nm": {"prior": m["rms_torque_nm"],
                                         "identified": a["rms_torque_nm"]},
                       "lost": {"prior": m["lost"], "identified": a["lost"]}})
    table3.sort(key=lambda row: (row["case"], row["controller"]))
    return Study(model, identified, folder, ident, true, (ex.condition_start, ex.condition),
                 prediction, table3)


def print_study(study: Study) -> None:
    est = study.ident.estimate
    c0, c1 = study.conditions
    print(f"excitation: condition number {c0:.4g} (random start) -> {c1:.4g}; on the recorded "
          f"data {est.condition:.3g}; {est.base.size} base parameters")
    rows = base_table(study.ident, study.true)
    scale = max(abs(r["true"]) for r in rows)
    print("(a) base parameters, largest first (all in study.json)")
    print(f"{'true':>9} {'prior':>9} {'identified':>10} {'std':>8}  base parameter")
    for r in sorted(rows, key=lambda r: -abs(r["true"]))[:12]:  # the expression whole
        print(f"{r['true']:>9.4g} {r['prior']:>9.4g} {r['identified']:>10.4g} "
              f"{r['std']:>8.2g}  {r['beta']}")
    err_p = max(abs(r["prior"] - r["true"]) for r in rows) / scale
    err_i = max(abs(r["identified"] - r["true"]) for r in rows) / scale
    print(f"largest error relative to the largest base parameter: prior {err_p:.2%}, identified "
          f"{err_i:.2%}")
    print("(b) torque prediction on held-out motion (the exercise), RMS over joints and samples")
    print(f"{'case':>5} {'RMS tau':>9} {'prior':>9} {'identified':>11} {'true model':>11}  "
          f"{'vs the truth: prior':>19} {'identified':>11}")
    for p in study.prediction:
        e = p["model_error"]
        print(f"{p['case']:>5} {p['rms_tau_nm']:>9.4f} {p['prior']:>9.4f} {p['identified']:>11.4f}"
              f" {p['true']:>11.4f}  {e['prior']:>19.4f} {e['identified']:>11.4f}")
    print("(c) Table 3 in the same worlds: controllers generated from the prior and the "
          "identified model")
    print(f"{'case':>5} {'controller':>10} {'err prior':>10} {'identified':>11} "
          f"{'tau prior':>10} {'identified':>11}  flag")
    for t in study.table3:
        e, q = t["rms_error_deg"], t["rms_torque_nm"]
        flag = " ".join(f"LOST with the {k} model" for k, v in t["lost"].items() if v)
        print(f"{t['case']:>5} {t['controller']:>10} {e['prior']:>10.4f} {e['identified']:>11.4f}"
              f" {q['prior']:>10.4f} {q['identified']:>11.4f}  {flag}")
    if any(any(t["lost"].values()) for t in study.table3):
        print("LOST: an exercised joint ended further from its reference than the exercise moves "
              "it: that controller does not track in this world (its figures are no result)")
    print(f"files in {study.folder}")
