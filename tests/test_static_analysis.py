"""Evidence about the generated C an integrator can sign: Frama-C Eva proves the absence of
run-time errors on every entry point (initialised and any-bits callers), and cppcheck's MISRA
C:2012 findings are exactly the rules of the deviation record. Each check is shown able to fail
on a planted defect."""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
from smcgen.codegen.generate import generate
from smcgen.fileio.folder import write
from smcgen.verify import eva, misra

from .support import FIGURES, ROOT, model, with_laws

pytestmark = pytest.mark.slow
ROBOTS = ("ets_marse", "puma560", "stanford")
# Every status the step may return from a state init made, on the box of eva.BOX: a torque
# (OK, SATURATED), or a sample refused because the law produced a non-finite value (a pivot
# the interval domain cannot prove positive) -- never NOT_INITIALIZED, BAD_GAINS or NULL.
INITIALISED_STATUSES = {0, 1, -1, -5}


@pytest.fixture(scope="module")
def reports(tmp_path_factory: pytest.TempPathFactory) -> dict[tuple[str, str], eva.EvaReport]:
    if not eva.available():
        pytest.skip("run ./setup.sh (frama-c-base)")
    work = tmp_path_factory.mktemp("eva")
    torque_only = work / "torque_only"
    write(generate(with_laws("ets_marse", ("computed_torque", "teach"), work / "m"),
                   kernels="controller").files, torque_only, "ets_marse")
    jobs = {(r, "double"): (ROOT / "generated" / r, "lp64") for r in ROBOTS}
    jobs[("ets_marse", "float")] = (ROOT / "generated" / "ets_marse", "lp64")
    jobs[("ets_marse torque laws", "double")] = (torque_only, "lp64")
    for precision in ("double", "float"):  # the 32-bit targets' data model (Cortex-M, rv32)
        jobs[("ets_marse ilp32", precision)] = (ROOT / "generated" / "ets_marse", "ilp32")
    with ThreadPoolExecutor(2) as pool:  # frama-c is single-threaded: one per core
        futures = {key: pool.submit(eva.analyse, folder, work / f"{key[0]}_{key[1]}".replace(
            " ", "_"), key[1], data_model=dm) for key, (folder, dm) in jobs.items()}
        return {key: f.result() for key, f in futures.items()}


@pytest.mark.parametrize("key", [(r, "double") for r in ROBOTS] + [
    ("ets_marse", "float"), ("ets_marse torque laws", "double"), ("ets_marse ilp32", "double"),
    ("ets_marse ilp32", "float")], ids=lambda k: " ".join(k))
def test_eva_finds_no_run_time_error(reports: dict, key: tuple[str, str]) -> None:
    report = reports[key]
    assert report.ok, "\n".join(str(a) for a in report.alarms)
    assert "100% coverage" in report.analysed, report.analysed
    robot = key[0].split()[0]
    bounds = report.tau_bounds()
    assert len(bounds) == model(robot).n
    for (lo, hi, _), lim in zip(bounds, model(robot).tau_max, strict=True):  # default tau_max
        assert -lim <= lo <= hi <= lim
    # and for any gains init accepts (arbitrary bytes that pass its checks): the drives' limits
    any_gains = report.tau_bounds_any_gains()
    assert len(any_gains) == model(robot).n
    for (lo, hi, _), lim in zip(any_gains, model(robot).tau_max, strict=True):
        assert -lim <= lo <= hi <= lim
    # Every kernel but those that solve with M0's pivots is bounded on the box (docs/firmware.md)
    solves = {"f", "dfdt", "ctrl_dyn"}
    for name, (lo, hi, nan) in report.kernel_bounds().items():
        if name not in solves:
            assert math.isfinite(lo) and math.isfinite(hi) and not nan, (name, lo, hi)
    assert report.statuses("step") <= INITIALISED_STATUSES
    assert report.statuses("set_gains") == {0}
    assert {-2, -3} <= report.statuses("any_step")  # garbage is refused, not used
    FIGURES.append(
        f"Frama-C Eva, {key[0]} ({key[1]}): {len(report.entry_points)} entry points, "
        f"0 alarms in {report.seconds:.0f} s; after one step |tau_i| <= "
        f"{', '.join(f'{b[1]:g}' for b in bounds)}"
        f"{' (NaN not excluded by the domain)' if any(b[2] for b in bounds) else ''}")


def test_eva_reports_a_planted_out_of_bounds_write(tmp_path: Path) -> None:
    """The check can fail: one loop bound made <= in the controller is an alarm."""
    if not eva.available():
        pytest.skip("run ./setup.sh (frama-c-base)")
    folder = tmp_path / "ets_marse"  # a small firmware folder: the check, not the robot
    write(generate(with_laws("ets_marse", ("teach",), tmp_path / "m"),
                   kernels="controller").files, folder, "ets_marse")
    src = folder / "ets_marse_controller.c"
    text = src.read_text()
    planted = "for (i = 0; i < N; ++i) { tau[i] = R(0.0); }"
    assert planted in text
    src.write_text(text.replace(planted, planted.replace("i < N", "i <= N")))
    report = eva.analyse(folder, tmp_path / "work")
    assert [a.function for a in report.alarms if "\\valid(" in a.text] == ["zero_torque"], \
        "\n".join(map(str, report.alarms))


@pytest.fixture(scope="module")
def misra_findings(tmp_path_factory: pytest.TempPathFactory) -> dict[tuple[str, str], list]:
    if not misra.available():
        pytest.skip("run ./setup.sh (cppcheck)")
    work = tmp_path_factory.mktemp("misra")
    keys = [(r, p) for r in ROBOTS for p in ("double", "float")]
    with ThreadPoolExecutor(2) as pool:
        futures = {k: pool.submit(misra.findings, ROOT / "generated" / k[0], work / f"{k[0]}_{k[1]}",
                                  ("-DSMC_USE_FLOAT",) if k[1] == "float" else ())
                   for k in keys}
        return {k: f.result() for k, f in futures.items()}


def test_misra_findings_are_all_in_the_deviation_record(misra_findings: dict) -> None:
    record = misra.record()
    for key, found in misra_findings.items():
        new = misra.unrecorded(found, record)
        assert not new, f"{key}: rules not in {misra.RECORD.name}:\n" + "\n".join(
            f"{f.file}:{f.line} rule {f.rule}" for f in new[:40])
    total = misra.counts([f for found in misra_findings.values() for f in found])
    FIGURES.append("MISRA C:2012 (cppcheck misra addon), 3 robots x 2 precisions: " + ", ".join(
        f"{rule} x{count}" for rule, count in sorted(
            total.items(), key=lambda kv: [int(x) for x in kv[0].split(".")])))


def test_the_deviation_record_lists_nothing_stale(misra_findings: dict) -> None:
    """Every deviation is still needed: a rule met by a template change leaves the record."""
    found = {f.rule for fs in misra_findings.values() for f in fs}
    stale = set(misra.record()) - found
    assert not stale, f"rules in {misra.RECORD.name} no generated file breaks any more: {stale}"


def test_misra_check_fails_on_a_rule_the_record_does_not_list(misra_findings: dict) -> None:
    record = misra.record()
    found = misra_findings[("ets_marse", "double")]
    smaller = {rule: d for rule, d in record.items() if rule != "15.5"}
    assert {f.rule for f in misra.unrecorded(found, smaller)} == {"15.5"}
    assert all(d.reason and d.category in ("required", "advisory") for d in record.values())
