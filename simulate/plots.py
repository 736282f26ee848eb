"""Figures: Fig. 3 (position, velocity, error and torque of the exercised joints) and the
campaign's ECDFs and scatter plots. Imports the loop's results only: nothing here runs a loop."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.ticker import LogLocator, NullFormatter, ScalarFormatter
from smcgen.derive.robot import RobotModel
from smcgen.laws import registry

from .loop import Run
from .scenario import Scenario


def _style(law: str) -> tuple[str, str]:
    """Colour and label of a law, as it declares them (Law.color, Law.label); a name no law
    of the registry has (a run read back from an older table) is drawn in black."""
    known = registry().get(law)
    return (known.color, known.short) if known else ("k", law)


def _styles(laws: list[str]) -> dict[str, tuple[str, str]]:
    return {law: _style(law) for law in laws}


def plot_fig3(all_runs: list[Run], model: RobotModel, folder: Path,
              scenario: Scenario | None = None) -> list[Path]:
    """One figure per case, named by what the case is (a subject wearing the robot, or a
    payload case of another robot's scenario)."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for subject in sorted({r.subject for r in all_runs}):
        runs = [r for r in all_runs if r.subject == subject]
        joints, labels = runs[0].joints, runs[0].labels
        fig, axes = plt.subplots(4, len(joints), figsize=(6 * len(joints), 10), sharex=True,
                                 squeeze=False)
        for col, (j, label) in enumerate(zip(joints, labels, strict=True)):
            ax = axes[:, col]
            ax[0].plot(runs[0].t, np.degrees(runs[0].q_d[:, j]), "r", lw=1.2, label="desired")
            ax[1].plot(runs[0].t, np.degrees(runs[0].qd_d[:, j]), "r", lw=1.2, label="desired")
            for run in runs:
                color, name = _style(run.controller)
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
            ax[3].set_xlabel("time (s)")
        # one legend for the figure, below the plots, where it covers no curve
        handles, names = axes[0, 0].get_legend_handles_labels()
        fig.legend(handles, names, loc="lower center", ncol=len(names), fontsize=9,
                   frameon=False)
        label = scenario.case_label(subject) if scenario else f"case {subject}"
        fig.suptitle(f"{model.title}: {label} (simulation)")
        fig.tight_layout(rect=(0, 0.04, 1, 1))
        path = folder / f"{model.name}_fig3_{label.replace(' ', '')}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


def _ecdf(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    x = np.sort(values[np.isfinite(values)])
    return x, np.arange(1, x.size + 1) / max(x.size, 1)


def plot_campaign(rows: list[dict], model: RobotModel, folder: Path,
                  laws: list[str]) -> list[Path]:
    """ECDFs of the RMS error of each law the rows hold, and the error against the drawn world."""
    folder.mkdir(parents=True, exist_ok=True)
    col = {k: np.array([r.get(k, np.nan) for r in rows], dtype=float) for k, v in rows[0].items()
           if not isinstance(v, str)}  # the hashes a row records are not figures
    styles = _styles(laws)  # the laws the rows hold (campaign.row_laws)
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    for law, (color, name) in styles.items():
        for a, metric, unit in ((ax[0], "rms_error_deg", "RMS error (deg)"),
                                (ax[1], "rms_torque_nm", "RMS torque (N m)")):
            x, y = _ecdf(col[f"{law}_{metric}"])
            a.step(x, y, where="post", color=color, label=name)
            a.set_xlabel(unit)
    ax[0].set_xscale("log")
    ax[0].xaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
    ax[0].xaxis.set_major_formatter(ScalarFormatter())
    ax[0].xaxis.set_minor_formatter(NullFormatter())
    ax[0].set_ylabel("share of draws")
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    fig.suptitle(f"{model.title}: {len(rows)} drawn worlds (simulation)")
    fig.tight_layout()
    ecdf = folder / "ecdf_rms_error.png"
    fig.savefig(ecdf, dpi=110)
    plt.close(fig)

    n = model.n
    drawn = [("wearer_mass_kg", "wearer mass (kg)") if "wearer_mass_kg" in col
             else ("payload_scale", "payload scale"),
             ("friction_scale", "friction scale"), ("disturbance_scale", "disturbance scale"),
             ("mean_mass_error", "mean link mass error")]
    col["mean_mass_error"] = np.mean([col[f"mass_error_{i + 1}"] for i in range(n)], axis=0)
    fig, ax = plt.subplots(1, len(drawn), figsize=(4 * len(drawn), 3.6), sharey=True)
    for a, (key, label) in zip(ax, drawn, strict=True):
        for law, (color, name) in styles.items():
            a.scatter(col[key], col[f"{law}_rms_error_deg"], s=6, color=color, alpha=0.5,
                      label=name)
        a.set_xlabel(label)
        a.set_yscale("log")  # ticks at 1, 2, 5 of each decade, written as plain numbers
        a.yaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
        a.yaxis.set_major_formatter(ScalarFormatter())
        a.yaxis.set_minor_formatter(NullFormatter())
        a.grid(alpha=0.3)
    ax[0].set_ylabel("RMS error (deg)")
    ax[0].legend(fontsize=8)
    errors = np.concatenate([col[f"{law}_rms_error_deg"] for law in styles])
    errors = errors[np.isfinite(errors) & (errors > 0)]
    if errors.size:  # down to the 1-2-5 tick below the lowest, so every cloud has a label
        e = float(errors.min())
        decade = 10.0 ** np.floor(np.log10(e))
        ax[0].set_ylim(bottom=max(m * decade for m in (1.0, 2.0, 5.0) if m * decade <= e))
    fig.suptitle(f"{model.title}: RMS error against each drawn quantity, {len(rows)} worlds "
                 "(simulation)")
    fig.tight_layout()
    scatter = folder / "error_vs_draw.png"
    fig.savefig(scatter, dpi=110)
    plt.close(fig)
    return [ecdf, scatter]
