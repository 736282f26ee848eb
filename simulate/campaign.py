"""A Monte Carlo campaign on Dask: both controllers on many drawn worlds, resumable.

Every run draws a world from the population (simulate/population.py, seeded per run), runs
N-SSOTSMC and SOSMC on it in the native closed loop (simulate/c_plant.py), and returns one row:
its draw and, per controller, RMS and largest error per exercised joint, RMS torque, chattering
(mean |dtau| and the torque power above 50 Hz), saturated share, refused samples and whether the
run stayed finite. Runs go to a Dask `distributed` cluster: a `LocalCluster` of single-threaded
worker processes here by default, or any running scheduler (`--scheduler tcp://host:8786`).
A run carries its inputs by content (simulate/bundle.py): workers need smcgen and nothing of
the client's file system, and gcc only on a platform other than the client's.

Rows are written as runs finish, a Parquet file per batch, each replaced atomically, so a killed
campaign keeps what it finished and the same command resumes: `campaign.json` records what the
rows depend on (the model's, scenario's and generated code's SHA-256, seed, options), every row
records the hashes it was computed with and is refused unless they are the campaign's, and a
folder holding another campaign's rows is refused rather than mixed. At the end:
`runs.parquet` and `runs.csv` (every row), `summary.json` and the plots (ECDFs of the RMS
error, error against the drawn parameters).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from smcgen.derive.errors import ModelError
from smcgen.derive.robot import RobotModel
from smcgen.fileio.atomic import replace_file, replacing
from smcgen.laws import DEFAULT_LAWS, paper_pair, registry

from smcgen import __version__
from smcgen.paths import default_generated

from . import start_offset
from .bundle import Bundle, pack, unpack
from .cluster import WORKER_WAIT, client_for, connect, interrupt_held, worker_address
from .loop import Run
from .population import draw
from .scenario import Scenario, load_scenario
from .world import build_world

IDENTITY = "campaign.json"
PARTS = "parts"
OWNED = (IDENTITY, PARTS, "runs.parquet", "runs.csv", "summary.json", "ecdf_rms_error.png",
         "error_vs_draw.png")
BATCH_SECONDS = 5.0  # rows are flushed to a part at least this often


@dataclass(frozen=True)
class Options:
    seed: int = 1
    duration: float | None = None  # s; None: the whole exercise
    gain_spread: float = 0.0
    substeps: int | None = None  # None: chosen by simulate/integration.py's criterion
    laws: tuple[str, ...] = DEFAULT_LAWS  # each draw runs each of these (the paper's pair)
    actuators: bool = False  # worlds with the scenario's drives, springs/bandwidth/delay drawn
    start_offset: bool = False  # each draw also starts away from a reference (posture drawn)


# --- one run (on a worker) --------------------------------------------------------------------

_CONTEXTS: dict[str, tuple] = {}  # per worker process, by bundle key: content, never paths


def _context(bundle: Bundle) -> tuple:
    """The model, scenario and native loop of `bundle`, unpacked and loaded once per process."""
    from .c_plant import CLoop

    if bundle.key not in _CONTEXTS:
        u = unpack(bundle)
        _CONTEXTS[bundle.key] = (u.model, u.scenario, CLoop(u.model, u.generated, u.library))
    return _CONTEXTS[bundle.key]


def _law_columns(law: str, joints: tuple[str, ...], run: Run | None) -> dict[str, Any]:
    """One controller's columns of a row; `run` None for a run whose plant diverged (NaN)."""
    keys = [f"{law}_{k}" for k in ("rms_error_deg", "max_error_deg", "rms_torque_nm",
                                   "mean_abs_dtau_nm", "power_above_50hz", "saturated_share")]
    keys += [f"{law}_{k}_{j}" for j in joints
             for k in ("rms_error_deg", "max_error_deg", "rms_torque_nm")]
    if run is None:
        return {**dict.fromkeys(keys, math.nan), f"{law}_refused": -1, f"{law}_finite": False,
                f"{law}_diverged": True, f"{law}_lost": True}
    m = run.metrics()
    by_joint = (m["rms_error_deg_by_joint"], m["max_error_deg"], m["rms_torque_nm_by_joint"])
    values = [m["rms_error_deg"], max(m["max_error_deg"].values()), m["rms_torque_nm"],
              m["chattering"]["mean_abs_dtau_nm"], m["chattering"]["power_above_50hz"],
              m["saturated_share"]]
    values += [v for per_joint in zip(*(d.values() for d in by_joint), strict=True)
               for v in per_joint]
    return {**dict(zip(keys, values, strict=True)), f"{law}_refused": m["errors"],
            f"{law}_finite": m["finite"], f"{law}_diverged": False, f"{law}_lost": m["lost"]}


def run_draw(run: int, bundle: Bundle, options: Options) -> dict[str, Any]:
    """One campaign run on a worker: the draw and both controllers' metrics, as one row with
    the hashes it was computed with. A failure names the worker."""
    try:
        return _row(run, bundle, options)
    except ModelError as exc:
        raise ModelError(f"worker {worker_address()}: {exc.file}", exc.field, exc.reason) from None
    except (OSError, subprocess.CalledProcessError, ArithmeticError, ValueError) as exc:
        first = (str(exc).strip().splitlines() or [""])[0]
        raise ModelError(f"worker {worker_address()}", f"(run {run})",
                         f"{type(exc).__name__}: {first}") from None


def _row(run: int, bundle: Bundle, options: Options) -> dict[str, Any]:
    model, scenario, loop = _context(bundle)
    d = draw(model, scenario, scenario.population, options.seed, run, options.gain_spread,
             options.actuators)
    spec = replace(d.world, substeps=options.substeps) if options.substeps else d.world
    world = build_world(model, spec, d.case)
    joints = tuple(model.joints[j].name for j in scenario.exercise.joints)
    row: dict[str, Any] = d.columns()
    t0 = time.perf_counter()
    for law in options.laws:
        try:
            run_ = loop.run(world, scenario.exercise, law, duration=options.duration,
                            seed=d.seed, gain_scale=d.gain_scale)
        except FloatingPointError:
            run_ = None
        row.update(_law_columns(law, joints, run_))
    if options.start_offset:
        row.update(_start_columns(model, world, loop, options, run, d.seed, d.gain_scale))
    row["seconds"] = time.perf_counter() - t0
    row.update(bundle.hashes)
    return row


def _start_columns(model: RobotModel, world: Any, loop: Any, options: Options, run: int,
                   seed: int, gain_scale: dict[str, np.ndarray] | None) -> dict[str, Any]:
    """The draw's world from a start the reference is away from (simulate/start_offset.py):
    posture, side and direction drawn from the run's own stream."""
    case = start_offset.draw(model, np.random.default_rng([options.seed, run, 38]))
    out: dict[str, Any] = {}
    for law in options.laws:
        try:
            f = start_offset.excursion(loop.run(world, case, law, duration=case.duration,
                                                seed=seed, gain_scale=gain_scale), case)
        except FloatingPointError:
            f = dict.fromkeys(("max_error_ratio", "moved_away_deg", "settled_error_deg"),
                              math.nan)
        out.update({f"{law}_{metric}": f[key] for metric, key in START_METRICS.items()})
    return out


# --- the campaign (on the client) -------------------------------------------------------------

def _identity(model: RobotModel, bundle: Bundle, options: Options) -> dict[str, Any]:
    return {"model": model.name, **bundle.hashes, "seed": options.seed,
            "duration": options.duration, "gain_spread": options.gain_spread,
            "substeps": options.substeps, "laws": list(options.laws), "smcgen": __version__,
            **({"actuators": True} if options.actuators else {}),  # a rigid folder's as before
            **({"start_offset": True} if options.start_offset else {})}


STEP_WORLDS = 4  # drawn worlds the integration step is chosen on (the campaign's first runs)


def _with_step(model: RobotModel, scenario: Scenario, generated: Path, library: Path,
               options: Options) -> Options:
    """`options` with the integration step: --substeps, or the fewest RK4 steps per sample
    that keep the per-sample error below the criterion of simulate/integration.py in the
    campaign's first drawn worlds (printed either way)."""
    from .c_plant import CLoop
    from .integration import choose_substeps

    td = model.controller.sample_time
    if options.substeps:
        print(f"integration: RK4 at td/{options.substeps} (--substeps; a drawn world whose "
              "friction needs a finer step to be stable gets it: docs/simulation.md)")
        return options
    loop = CLoop(model, generated, library)
    draws = [draw(model, scenario, scenario.population, options.seed, run, options.gain_spread,
                  options.actuators) for run in range(STEP_WORLDS)]
    worlds = [build_world(model, d.world, d.case) for d in draws]
    if options.actuators:  # the driven state's criterion, from the scenario's step
        from .actuated import MAX_SUBSTEPS
        from .integration import driven_substeps

        choice = driven_substeps(loop, worlds, scenario.exercise, td, MAX_SUBSTEPS,
                                 duration=options.duration)
        print(f"integration: RK4 at td/{choice.substeps} (with drives; the scenario's "
              f"td/{worlds[0].substeps} refined until it holds): largest per-sample error "
              f"{choice.error_counts:.2g} encoder counts against td/80 over {len(worlds)} "
              "drawn worlds")
        return replace(options, substeps=choice.substeps)
    choice = choose_substeps(loop, worlds, scenario.exercise, td, options.duration)
    print(f"integration: {choice.describe(td)}")
    return replace(options, substeps=choice.substeps)


def _check_folder(out: Path, identity: dict[str, Any]) -> bool:
    """Whether `out` is already this campaign's (True), free for it (False), or neither (a
    `ModelError`, nothing written)."""
    if out.exists() and not out.is_dir():
        raise ModelError(str(out), "--out", "exists and is not a folder")
    ident = out / IDENTITY
    if ident.is_file():
        try:
            old = json.loads(ident.read_text())
        except ValueError:
            raise ModelError(str(ident), "(file)", "unreadable: not a campaign's "
                             "identity file (nothing was written)") from None
        for key, value in identity.items():
            if key != "smcgen" and old.get(key) != value:
                raise ModelError(str(ident), key, f"this folder holds a campaign with {key} = "
                                 f"{old.get(key)!r}, not {value!r}: choose another --out "
                                 "(nothing was written)")
        return True
    clash = [name for name in OWNED if (out / name).exists()]
    if clash:
        raise ModelError(str(out / clash[0]), "--out", "exists and was not written by a "
                         "campaign: choose another --out (nothing was written)")
    return False


def _claim(out: Path, identity: dict[str, Any]) -> None:
    out.mkdir(parents=True, exist_ok=True)
    replace_file(out / IDENTITY, json.dumps(identity, indent=1) + "\n")


def _result(future: Any, out: Path) -> dict[str, Any]:
    """A run's row; a scheduler lost mid-campaign (it stopped, the network went) is one line,
    the finished runs being kept."""
    from concurrent.futures import CancelledError

    try:
        return future.result()
    except (CancelledError, OSError) as exc:
        raise ModelError("--scheduler", "(option)", f"lost the cluster mid-campaign "
                         f"({type(exc).__name__}): the finished runs are kept in {out}; the "
                         "same command resumes") from None


def _check_row(row: dict[str, Any], hashes: dict[str, str], where: str) -> dict[str, Any]:
    """A row computed with other inputs than the campaign's (a worker that saw another copy of
    the model) is refused, never mixed in."""
    wrong = {k: row.get(k) for k, v in hashes.items() if row.get(k) != v}
    if wrong:
        key, got = next(iter(wrong.items()))
        raise ModelError(where, key, f"run {row.get('run')} was computed with {key} "
                         f"{str(got)[:16]}, the campaign's is {hashes[key][:16]}: refused")
    return row


def _read_parts(out: Path, hashes: dict[str, str]) -> list[dict[str, Any]]:
    """The rows of the parts written so far, each checked against the campaign's hashes. A part
    that cannot be read (cut short by something else than smcgen, whose writes are atomic) is
    set aside as `<part>.unreadable` and its runs are done again."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    rows: list[dict[str, Any]] = []
    folder = out / PARTS
    if not folder.is_dir():
        return rows
    for tmp in folder.glob(".*.tmp"):  # a write killed before its rename
        tmp.unlink(missing_ok=True)
    for part in sorted(folder.glob("part-*.parquet")):
        try:
            table = pq.read_table(part).to_pylist()
        except (pa.ArrowException, OSError):
            part.rename(part.with_name(part.name + ".unreadable"))
            print(f"smcgen campaign: {part} is unreadable: set aside, its runs are done again",
                  file=sys.stderr)
            continue
        rows.extend(_check_row(r, hashes, str(part)) for r in table)
    return rows


def _write_table(rows: list[dict[str, Any]], path: Path) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    with replacing(path) as tmp:
        pq.write_table(pa.Table.from_pylist(rows), tmp)


def run_campaign(model: RobotModel, runs: int, out: Path, options: Options = Options(),
                 scheduler: str | None = None, workers: int = 2,
                 generated: Path | None = None, scenario_file: str | None = None,
                 progress: bool = True,
                 on_row: Callable[[dict[str, Any]], None] | None = None,
                 worker_wait: float = WORKER_WAIT) -> list[dict[str, Any]]:
    """Run (or resume) a campaign of `runs` draws into `out`; returns every row, by run. The
    runs carry their inputs by content (simulate/bundle.py), so workers need no path of ours;
    nothing is written to `out` before the cluster is reached."""
    with interrupt_held():  # the start, until the runs are submitted: a Ctrl-C is raised after
        from dask.distributed import as_completed

        from .c_plant import build

        if model.controller is None:
            raise ModelError(model.path, "controller", "a campaign needs a [controller] section")
        scenario = load_scenario(model, scenario_file)  # a bad file fails before any worker
        if scheduler:  # a scheduler that is not there is said at once, before local work
            connect(scheduler, worker_wait).close()
        generated = (generated or default_generated(model.name)).resolve()
        library = build(model, generated)  # checks the code is the model's; shipped to workers
        options = _with_step(model, scenario, generated, library, options)
        bundle = pack(model, scenario, generated, library)
        identity = _identity(model, bundle, options)
        claimed = _check_folder(out, identity)
        rows = {r["run"]: r for r in _read_parts(out, bundle.hashes) if r["run"] < runs}
    todo = [i for i in range(runs) if i not in rows]
    bar = None
    if todo:
        with client_for(scheduler, workers, worker_wait) as client:
            with interrupt_held():
                if not claimed:  # the cluster is there: now the folder is the campaign's
                    _claim(out, identity)
                (out / PARTS).mkdir(exist_ok=True)
                parts = len(list((out / PARTS).glob("part-*.parquet*")))
                if progress:
                    from tqdm import tqdm

                    bar = tqdm(total=runs, initial=len(rows), unit="run",
                               desc=f"campaign {model.name}", dynamic_ncols=True)
                shipped = client.scatter(bundle, broadcast=True)
                futures = client.map(run_draw, todo, bundle=shipped, options=options,
                                     pure=False)
            batch: list[dict[str, Any]] = []
            last = time.monotonic()
            try:
                for fut in as_completed(futures):
                    row = _check_row(_result(fut, out), bundle.hashes, "(a worker)")
                    rows[row["run"]] = row
                    batch.append(row)
                    if on_row:
                        on_row(row)
                    if bar:
                        bar.update(1)
                    if time.monotonic() - last >= BATCH_SECONDS:
                        _write_table(batch, out / PARTS / f"part-{parts:05d}.parquet")
                        parts, batch, last = parts + 1, [], time.monotonic()
            finally:  # interrupted or not, what finished is kept
                if batch:
                    _write_table(batch, out / PARTS / f"part-{parts:05d}.parquet")
                for f in futures:
                    f.cancel()
                if bar:
                    bar.close()
    elif not claimed:
        _claim(out, identity)
    ordered = [rows[i] for i in range(runs)]
    _write_table(ordered, out / "runs.parquet")
    _write_csv(ordered, out / "runs.csv")
    summary = summarise(ordered, scenario)
    replace_file(out / "summary.json", json.dumps(summary, indent=1) + "\n")
    from .plots import plot_campaign

    plot_campaign(ordered, model, out, row_laws(ordered))
    return ordered


def _write_csv(rows: list[dict[str, Any]], path: Path) -> None:
    import pyarrow as pa
    import pyarrow.csv as pcsv

    with replacing(path) as tmp:
        pcsv.write_csv(pa.Table.from_pylist(rows), tmp)


SUMMARY_METRICS = ("rms_error_deg", "max_error_deg", "rms_torque_nm", "mean_abs_dtau_nm",
                   "saturated_share")
# With --start-offset: row column -> simulate/start_offset.py's figure.
START_METRICS = {"start_error_ratio": "max_error_ratio", "start_moved_away_deg": "moved_away_deg",
                 "start_settled_deg": "settled_error_deg"}


def summarise(rows: list[dict[str, Any]], scenario: Scenario | None = None) -> dict[str, Any]:
    """Median, 95th percentile and worst case per controller and metric, and the share of draws
    where N-SSOTSMC beats SOSMC on error and on torque (over runs where both stayed finite)."""
    out: dict[str, Any] = {"runs": len(rows), "controllers": {}}
    for law in row_laws(rows):
        finite = [r for r in rows if r[f"{law}_finite"]]
        entry: dict[str, Any] = {"finite": len(finite),
                                 "diverged": sum(bool(r[f"{law}_diverged"]) for r in rows),
                                 "lost": sum(bool(r.get(f"{law}_lost", False)) for r in rows),
                                 "refused_samples": int(sum(max(r[f"{law}_refused"], 0)
                                                            for r in rows))}
        for metric in _metrics(rows):
            v = np.array([r[f"{law}_{metric}"] for r in finite], dtype=float)
            entry[metric] = ({"median": float(np.median(v)),
                              "p95": float(np.percentile(v, 95)), "worst": float(v.max())}
                             if v.size else None)
        out["controllers"][law] = entry
    a, b = paper_pair()  # the proposed law against the baseline, draw by draw
    both = [r for r in rows if r.get(f"{a}_finite") and r.get(f"{b}_finite")]
    for key, metric in (("error", "rms_error_deg"), ("torque", "rms_torque_nm")):
        out[f"{a}_better_{key}_share"] = (
            float(np.mean([r[f"{a}_{metric}"] < r[f"{b}_{metric}"] for r in both]))
            if both else None)
    return out


def _metrics(rows: list[dict[str, Any]]) -> tuple[str, ...]:
    """The summary's metrics; the start offset's where the rows have them."""
    laws = row_laws(rows)
    start = tuple(m for m in START_METRICS if laws and f"{laws[0]}_{m}" in rows[0])
    return SUMMARY_METRICS + start


def row_laws(rows: list[dict[str, Any]]) -> list[str]:
    """The laws a campaign's rows hold, in the order of their columns."""
    return [k[: -len("_finite")] for k in (rows[0] if rows else {}) if k.endswith("_finite")]


def print_summary(summary: dict[str, Any], seconds: float | None = None) -> None:
    runs = summary["runs"]
    timing = f" in {seconds:.0f} s" if seconds is not None else ""
    print(f"campaign: {runs} runs{timing}; per controller over its finite runs")
    print(f"{'controller':>15} {'metric':>18} {'median':>10} {'p95':>10} {'worst':>10}")
    for law, entry in summary["controllers"].items():
        for metric in SUMMARY_METRICS + tuple(START_METRICS):
            s = entry.get(metric)
            if s is None:
                continue
            print(f"{law:>15} {metric:>18} {s['median']:>10.4f} {s['p95']:>10.4f} "
                  f"{s['worst']:>10.4f}")
        print(f"{law:>15} {'finite runs':>18} {entry['finite']:>10d} of {runs}; diverged "
              f"{entry['diverged']}, lost (strayed further than the motion) "
              f"{entry.get('lost', 0)}, refused samples {entry['refused_samples']}")
    a, b = (registry()[name] for name in paper_pair())
    e, t = summary[f"{a.name}_better_error_share"], summary[f"{a.name}_better_torque_share"]
    if e is not None:
        print(f"{a.short} beats {b.short} on RMS error in {e:.1%} of the draws, on RMS torque "
              f"in {t:.1%}")
