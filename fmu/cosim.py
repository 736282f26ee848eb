"""A small co-simulation master over FMPy's FMU classes: the controller FMU and the plant FMU
coupled at the controller's period, as smcgen's native loop couples the same C.

Each sample, in the native loop's order (Gauss-Seidel, the controller first): the plant's
encoder noise input is set and its reading taken, the controller steps on it and the
reference row, and its torque is held over the plant's step. The controller is initialised on
the encoder's reading at rest (noise row 0) and row k + 1 is sample k's, as in
simulate/loop.py, so with the same reference table and draws the two loops run the same
operations on the same numbers.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass
class Logs:
    tau: np.ndarray  # (steps, n), the controller's output at each sample
    q_meas: np.ndarray  # (steps, n), the encoder reading it stepped on
    counts: np.ndarray  # (steps, n), the same in counts
    status: np.ndarray  # (steps,)


def value_references(path: Path | str) -> dict[str, int]:
    """Each variable's value reference, by name, from the FMU's model description."""
    from fmpy import read_model_description

    return {v.name: v.valueReference for v in read_model_description(str(path)).modelVariables}


class _Unit:
    """One FMU through FMPy, with FMI 2 and 3 behind one set of calls."""

    def __init__(self, path: Path, name: str) -> None:
        from fmpy import extract, read_model_description

        self.md = read_model_description(str(path))
        self.version = int(self.md.fmiVersion.split(".")[0])
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.folder = extract(str(path))
        kwargs = {"guid": self.md.guid, "unzipDirectory": self.folder,
                  "modelIdentifier": self.md.coSimulation.modelIdentifier,
                  "instanceName": name}
        if self.version == 2:
            from fmpy.fmi2 import FMU2Slave

            self.fmu = FMU2Slave(**kwargs)
            self.fmu.instantiate()
            self.fmu.setupExperiment(startTime=0.0)
            self.fmu.enterInitializationMode()
        else:
            from fmpy.fmi3 import FMU3Slave

            self.fmu = FMU3Slave(**kwargs)
            self.fmu.instantiate()
            self.fmu.enterInitializationMode(startTime=0.0)

    def refs(self, names: list[str]) -> list[int]:
        return [self.vr[n] for n in names]

    def set_real(self, refs: list[int], values) -> None:
        values = [float(v) for v in values]
        (self.fmu.setReal if self.version == 2 else self.fmu.setFloat64)(refs, values)

    def get_real(self, refs: list[int]) -> np.ndarray:
        return np.array((self.fmu.getReal if self.version == 2 else self.fmu.getFloat64)(refs))

    def set_int(self, refs: list[int], values) -> None:
        (self.fmu.setInteger if self.version == 2 else self.fmu.setInt32)(refs, list(values))

    def get_int(self, refs: list[int]) -> np.ndarray:
        return np.array((self.fmu.getInteger if self.version == 2 else self.fmu.getInt32)(refs))

    def step(self, t: float, h: float) -> None:
        self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()
        shutil.rmtree(self.folder, ignore_errors=True)


def run(controller: Path, plant: Path, joints: list[str], refs: np.ndarray,
        noise: np.ndarray, law_code: int | None = None, scheme: str = "gauss-seidel") -> Logs:
    """`refs` (steps, 4, n): q_d, qd_d, qdd_d, qddd_d per sample; `noise` (steps + 1, n).

    `scheme` "jacobi" steps both units on the values exchanged at the end of the previous
    step, as a parallel master (libcosim's fixed-step algorithm) does: the controller reads
    the encoder's reading left by the plant's last step, the plant applies the torque of the
    controller's last step, so the command reaches the plant one sample late (the first
    sample's torque is the output's start value, 0)."""
    steps, n = refs.shape[0], len(joints)
    c, p = _Unit(controller, "controller"), _Unit(plant, "plant")
    try:
        td = float(c.md.defaultExperiment.stepSize)
        z, meas_vr = p.refs([f"z.{j}" for j in joints]), p.refs([f"q_meas.{j}" for j in joints])
        counts_vr = p.refs([f"counts.{j}" for j in joints])
        q_vr = c.refs([f"q.{j}" for j in joints])
        ref_vr = [c.refs([f"{r}.{j}" for j in joints]) for r in ("q_d", "qd_d", "qdd_d",
                                                                     "qddd_d")]
        tau_vr, status_vr = c.refs([f"tau.{j}" for j in joints]), c.refs(["status"])
        p.fmu.exitInitializationMode()
        p.set_real(z, noise[0])
        c.set_real(q_vr, p.get_real(meas_vr))
        if law_code is not None:
            c.set_int(c.refs(["law"]), [law_code])
        c.fmu.exitInitializationMode()
        logs = Logs(np.zeros((steps, n)), np.zeros((steps, n)), np.zeros((steps, n), int),
                    np.zeros(steps, int))
        t, jacobi = 0.0, scheme == "jacobi"
        tau_in = p.refs([f"tau.{j}" for j in joints])
        meas, counts, tau = p.get_real(meas_vr), p.get_int(counts_vr), np.zeros(n)
        for k in range(steps):
            if not jacobi:  # the reading at this sample, then the torque computed from it
                p.set_real(z, noise[k + 1])
                meas, counts = p.get_real(meas_vr), p.get_int(counts_vr)
            c.set_real(q_vr, meas)
            for vr, row in zip(ref_vr, refs[k], strict=True):
                c.set_real(vr, row)
            c.step(t, td)
            logs.q_meas[k], logs.counts[k] = meas, counts
            if not jacobi:
                tau = c.get_real(tau_vr)
            p.set_real(tau_in, tau)
            p.step(t, td)
            logs.tau[k], logs.status[k] = c.get_real(tau_vr), c.get_int(status_vr)[0]
            if jacobi:  # exchanged after both steps
                tau = logs.tau[k]
                p.set_real(z, noise[k + 1])
                meas, counts = p.get_real(meas_vr), p.get_int(counts_vr)
            t += td
        return logs
    finally:
        c.close()
        p.close()
