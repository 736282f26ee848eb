"""Campaigns on Dask: seeded draws, rows kept as runs finish, resume, refusal of foreign folders.
Mirrors simulate/population.py and simulate/campaign.py (small: 20 runs of 0.5 s)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from smcgen.derive.errors import ModelError
from smcgen.simulate import start_offset
from smcgen.simulate.campaign import Options, run_campaign, summarise
from smcgen.simulate.population import draw
from smcgen.simulate.scenario import load_scenario

from .support import ROOT, model

OPTIONS = Options(seed=5, duration=0.5)


def _comparable(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "seconds"} for r in rows]


def test_draws_are_seeded_per_run_and_within_the_population() -> None:
    m = model("ets_marse")
    sc = load_scenario(m)
    pop = sc.population
    a = [draw(m, sc, pop, 1, i) for i in range(200)]
    again = draw(m, sc, pop, 1, 123)
    assert again.columns() == a[123].columns()  # run i is run i, whatever else is drawn
    assert draw(m, sc, pop, 2, 123).columns() != a[123].columns()
    heights = np.array([d.case.wearer_height for d in a])
    bmi = np.array([d.case.wearer_mass / d.case.wearer_height**2 for d in a])
    assert heights.min() >= 1.55 and heights.max() <= 1.95
    assert bmi.min() >= 18.5 - 1e-9 and bmi.max() <= 35 + 1e-9
    assert abs(np.median(heights) - 1.75) < 0.02
    errors = np.array([d.world.mass_error for d in a])
    assert np.abs(errors).max() <= 0.3 and errors.std() > 0.1


@pytest.mark.slow
def test_twenty_runs_interrupted_then_resumed(tmp_path: Path) -> None:
    """A campaign stopped after 7 runs keeps them; the same call then runs only the other 13,
    and the rows are those of an uninterrupted campaign of the same seed."""
    m = model("ets_marse")
    out = tmp_path / "resumed"
    seen: list[int] = []

    def stop_after_seven(row: dict) -> None:
        seen.append(row["run"])
        if len(seen) == 7:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_campaign(m, 20, out, OPTIONS, progress=False, on_row=stop_after_seven)
    kept = list((out / "parts").glob("part-*.parquet"))
    assert kept and not (out / "runs.parquet").exists()
    fresh: list[int] = []
    resumed = run_campaign(m, 20, out, OPTIONS, progress=False,
                           on_row=lambda r: fresh.append(r["run"]))
    assert sorted(fresh) == sorted(set(range(20)) - set(seen[:7]))
    straight = run_campaign(m, 20, tmp_path / "straight", OPTIONS, progress=False)
    assert _comparable(resumed) == _comparable(straight)
    assert [r["run"] for r in resumed] == list(range(20))
    assert all(r["nsotsmc_finite"] and r["sosmc_finite"] for r in resumed)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["runs"] == 20
    for name in ("runs.parquet", "runs.csv", "ecdf_rms_error.png", "error_vs_draw.png"):
        assert (out / name).stat().st_size > 0
    # Growing the campaign reuses every finished run.
    more: list[int] = []
    run_campaign(m, 23, out, OPTIONS, progress=False, on_row=lambda r: more.append(r["run"]))
    assert sorted(more) == [20, 21, 22]


def test_foreign_or_other_campaign_folder_is_refused(tmp_path: Path) -> None:
    m = model("ets_marse")
    mine = tmp_path / "notes"
    mine.mkdir()
    (mine / "runs.csv").write_text("my own data\n")
    with pytest.raises(ModelError, match="not written by a campaign"):
        run_campaign(m, 2, mine, OPTIONS, progress=False)
    assert (mine / "runs.csv").read_text() == "my own data\n"
    assert sorted(p.name for p in mine.iterdir()) == ["runs.csv"]
    done = tmp_path / "seed5"
    run_campaign(m, 2, done, OPTIONS, progress=False)
    with pytest.raises(ModelError) as exc:
        run_campaign(m, 2, done, Options(seed=6, duration=0.5), progress=False)
    assert exc.value.field == "seed" and exc.value.file.endswith("campaign.json")


def test_summary_statistics() -> None:
    rows = []
    for i in range(100):
        row = {"run": i}
        for law, scale in (("nsotsmc", 1.0), ("sosmc", 2.0)):
            row.update({f"{law}_{k}": scale * (i + 1) for k in (
                "rms_error_deg", "max_error_deg", "mean_abs_dtau_nm", "saturated_share")})
            row[f"{law}_rms_torque_nm"] = (100 - i) if law == "nsotsmc" else 50.0
            row.update({f"{law}_finite": True, f"{law}_diverged": False, f"{law}_refused": 0})
        rows.append(row)
    rows[3]["sosmc_finite"] = False  # left out of SOSMC's statistics and of the shares
    s = summarise(rows)
    e = s["controllers"]["nsotsmc"]["rms_error_deg"]
    assert e == {"median": 50.5, "p95": pytest.approx(95.05), "worst": 100.0}
    assert s["controllers"]["sosmc"]["finite"] == 99
    assert s["nsotsmc_better_error_share"] == 1.0
    assert s["nsotsmc_better_torque_share"] == pytest.approx(49 / 99)  # i = 51..99


def test_cli_campaign_on_a_robot_without_wearer(tmp_path: Path) -> None:
    out = tmp_path / "puma"
    p = subprocess.run([sys.executable, "-m", "smcgen", "campaign", "puma560", "--runs", "4",
                        "--duration", "0.3", "--out", str(out), "--no-progress",
                        "--gain-spread", "0.1"], capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 0, p.stderr
    assert "N-SSOTSMC beats SOSMC on RMS error" in p.stdout
    header = (out / "runs.csv").read_text().splitlines()[0]
    assert "payload_scale" in header and "gain_lambda_1" in header
    bad = subprocess.run([sys.executable, "-m", "smcgen", "campaign", "puma560", "--runs",
                          "4", "--gain-spread", "1.5", "--out", str(tmp_path / "x")],
                         capture_output=True, text=True, cwd=ROOT)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr


@pytest.mark.slow
def test_the_integration_step_meets_its_criterion_and_no_finer() -> None:
    """simulate/integration.py: the step chosen keeps the per-sample error below the criterion
    (in encoder counts, against td/80) in the drawn worlds, the error falls with the step, and
    a step one coarser than chosen (where there is one) fails it."""
    from smcgen.simulate.c_plant import CLoop
    from smcgen.simulate.integration import CANDIDATES, TOLERANCE_COUNTS, choose_substeps
    from smcgen.simulate.world import build_world

    m = model("ets_marse")
    sc = load_scenario(m)
    loop = CLoop(m)
    worlds = [build_world(m, d.world, d.case) for d in (draw(m, sc, sc.population, 1, r)
                                                      for r in range(2))]
    td = m.controller.sample_time
    choice = choose_substeps(loop, worlds, sc.exercise, td, duration=2.0)
    assert choice.error_counts <= TOLERANCE_COUNTS
    strict = choose_substeps(loop, worlds, sc.exercise, td, duration=2.0,
                             tolerance=choice.error_counts / 10)
    assert strict.substeps > choice.substeps or strict.substeps == CANDIDATES[-1]
    assert strict.error_counts < choice.error_counts
    assert "encoder counts" in choice.describe(td)


@pytest.mark.slow
def test_an_unreadable_part_is_set_aside_and_its_runs_redone(tmp_path: Path,
                                                             capsys: pytest.CaptureFixture) -> None:
    m = model("ets_marse")
    out = tmp_path / "c"
    options = Options(seed=5, duration=0.3, substeps=1)
    first = run_campaign(m, 4, out, options, progress=False)
    part = sorted((out / "parts").glob("part-*.parquet"))[0]
    part.write_bytes(part.read_bytes()[:100])  # cut short by something else than smcgen
    again = run_campaign(m, 4, out, options, progress=False)
    assert _comparable(again) == _comparable(first)
    assert (part.parent / (part.name + ".unreadable")).is_file()
    assert "set aside" in capsys.readouterr().err


def test_a_bundle_with_another_native_loop_is_another_cache_entry(tmp_path: Path) -> None:
    """The worker's cache is keyed by everything the bundle carries, the native loop's library
    included: a loop built from other sources (a development install, the same version) is
    never loaded from an older entry."""
    import dataclasses

    from smcgen.simulate.bundle import pack, unpack
    from smcgen.simulate.c_plant import build

    from smcgen.paths import default_generated

    m = model("ets_marse")
    generated = default_generated(m.name)
    bundle = pack(m, load_scenario(m), generated, build(m, generated))
    assert bundle.library is not None
    other = dataclasses.replace(bundle, library=(bundle.library[0], bundle.library[1] + b"\0"))
    assert other.key != bundle.key
    for b in (bundle, other):
        lib = unpack(b).library
        assert lib is not None and lib.read_bytes() == b.library[1]


def test_a_campaign_with_start_offsets_adds_their_columns(tmp_path: Path) -> None:
    """--start-offset: each draw also starts away from the reference; the rows carry the
    excursion figures and the summary their statistics."""
    m = model("ets_marse")
    options = Options(seed=5, duration=0.3, laws=("nsotsmc",), start_offset=True)
    rows = run_campaign(m, 2, tmp_path / "c", options, progress=False)
    assert all(np.isfinite(r["nsotsmc_start_error_ratio"]) for r in rows)
    assert all(r["nsotsmc_start_moved_away_deg"] < start_offset.MOVED_AWAY_LIMIT_DEG for r in rows)
    s = summarise(rows)["controllers"]["nsotsmc"]
    assert s["start_error_ratio"]["worst"] == max(r["nsotsmc_start_error_ratio"] for r in rows)


def test_a_generic_scenario_is_identified_by_its_content() -> None:
    """A robot without a scenario file: the rows' scenario_sha256 is the digest of the generic
    scenario's content, so a change to it shows in the rows (it used to read "generic")."""
    from dataclasses import replace

    from smcgen.simulate.bundle import pack
    from smcgen.simulate.scenario import generic_scenario

    m = model("stanford")
    g = generic_scenario(m)
    bundle = pack(m, g, ROOT / "generated" / "stanford", None)
    assert bundle.scenario_sha256 == f"generic:{g.digest()}" and len(g.digest()) == 64
    changed = replace(g, world=replace(g.world, substeps=g.world.substeps + 1))
    assert changed.digest() != g.digest()
    assert generic_scenario(model("puma560")).digest() != g.digest()


def test_a_local_cluster_leaves_the_environment_as_it_was(tmp_path: Path) -> None:
    """distributed's nanny sets OPENBLAS_NUM_THREADS=1 (and OMP, MKL, MALLOC_TRIM) in the
    client's own environment: every later subprocess of the session (an `smcgen excite`) then
    ran single-threaded BLAS, and optimised to another trajectory. The campaign restores it."""
    import os

    before = dict(os.environ)
    run_campaign(model("ets_marse"), 1, tmp_path / "c", Options(seed=5, duration=0.1,
                                                                laws=("nsotsmc",)),
                 progress=False)
    assert dict(os.environ) == before
