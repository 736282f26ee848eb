"""Fig. 3 analogue: position, velocity, position error and torque of the exercised joints."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from .simulate import Comparison

STYLE = {"nsotsmc": ("tab:blue", "N-SSOTSMC + TDE"), "sosmc": ("tab:orange", "SOSMC")}


def plot_fig3(result: Comparison, folder: Path) -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for subject in sorted({r.subject for r in result.runs}):
        runs = [r for r in result.runs if r.subject == subject]
        joints, labels = runs[0].joints, runs[0].labels
        fig, axes = plt.subplots(4, len(joints), figsize=(6 * len(joints), 10), sharex=True,
                                 squeeze=False)
        for col, (j, label) in enumerate(zip(joints, labels, strict=True)):
            ax = axes[:, col]
            ax[0].plot(runs[0].t, np.degrees(runs[0].q_d[:, j]), "r", lw=1.2, label="desired")
            ax[1].plot(runs[0].t, np.degrees(runs[0].qd_d[:, j]), "r", lw=1.2, label="desired")
            for run in runs:
                color, name = STYLE.get(run.controller, ("k", run.controller))
                ax[0].plot(run.t, np.degrees(run.q[:, j]), color=color, lw=0.8, label=name)
                ax[1].plot(run.t, np.degrees(run.v[:, j]), color=color, lw=0.8, label=name)
                ax[2].plot(run.t, np.degrees(run.q[:, j] - run.q_d[:, j]), color=color, lw=0.8,
                           label=name)
                ax[3].plot(run.t, run.tau[:, j], color=color, lw=0.6, label=name)
            ax[0].set_title(label)
            for a, unit in zip(ax, ("position (deg)", "velocity (deg/s)", "error (deg)",
                                    "torque (N m)"), strict=True):
                a.set_ylabel(unit)
                a.grid(alpha=0.3)
            ax[0].legend(fontsize=8)
            ax[3].set_xlabel("time (s)")
        fig.suptitle(f"{result.model.title}: subject {subject} (simulation)")
        fig.tight_layout()
        path = folder / f"{result.model.name}_fig3_subject{subject}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths
