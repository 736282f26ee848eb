"""`smcgen verify` passes on every model, and its checks can fail."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from smcgen.bindings.runtime import Library, build, read_layout
from smcgen.codegen.generate import generate
from smcgen.derive.model import load_model
from smcgen.fileio.folder import write
from smcgen.oracle.pinocchio_model import PinocchioDynamics
from smcgen.oracle.reference import ReferenceController
from smcgen.verify import checks

from .support import FIGURES, ROOT, model, pinocchio


@pytest.mark.parametrize("name", ["ets_marse", "puma560", "stanford"])  # stanford: a slider
def test_verify_passes(name: str) -> None:
    report = checks.run_checks(model(name), states=300, loop_seconds=1.0)
    for c in report.checks:
        FIGURES.append(f"verify {name}: {c.name}: max rel err {c.max_rel_err:.2e} (tol {c.tol:g})")
    failed = [c for c in report.checks if not c.passed]
    assert not failed, failed
    names = " ".join(c.name for c in report.checks)
    for part in ("kernel dfdt", "nsotsmc step torque", "nsotsmc closed loop torque",
                 "float build", "sosmc step torque", "sosmc closed loop torque"):
        assert part in names


@pytest.mark.slow
def test_cli_json_and_exit_code(tmp_path: Path) -> None:
    out = tmp_path / "verify.json"
    proc = subprocess.run([sys.executable, "-m", "smcgen.cli", "verify",
                           str(ROOT / "models" / "ets_marse.toml"), "--states", "50",
                           "--loop-seconds", "1",
                           "--json", str(out)], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    data = json.loads(out.read_text())
    assert data["passed"] is True
    assert {"name", "max_abs_err", "max_rel_err", "tol", "passed"} <= set(data["checks"][0])
    assert "passed, 0 failed" in proc.stdout


# (1 ms, backward differences) is left out: with Table 2's gains, tuned for 500 us, that loop
# saturates from its fifth sample on in C and reference alike (the discrete loop is unstable
# at that td), and a bang-bang loop
# amplifies rounding into different saturation patterns, so there is nothing to compare.
@pytest.mark.parametrize("td, estimator", [(1e-3, "lowpass"), (2.5e-4, "lowpass"),
                                           (2.5e-4, "backward")],
                         ids=["1ms-lowpass", "250us-lowpass", "250us-backward"])
def test_td_set_at_run_time_matches_the_reference(td: float, estimator: str) -> None:
    """The code generated for td = 500 us, run at another td set in the gains: the C filter
    and TDE follow, and the closed loop matches the reference (whose filter is scipy's)."""
    m = model("ets_marse")
    result = checks.check_closed_loop(m, pinocchio("ets_marse"), "nsotsmc", 1.0, False,
                                      td=td, estimator=estimator)
    for c in result:
        FIGURES.append(f"td = {td:g} s, {estimator}: {c.name}: {c.max_rel_err:.2e} ({c.detail})")
    assert all(c.passed for c in result), result
    assert f"{round(1.0 / td)} steps" in result[0].detail


def test_verify_and_simulate_use_the_folder_generate_wrote(tmp_path: Path) -> None:
    model_file = str(ROOT / "models" / "puma560.toml")
    out = tmp_path / "elsewhere"
    cli = [sys.executable, "-m", "smcgen.cli"]
    subprocess.run([*cli, "generate", model_file, "--out", str(out)], check=True,
                   capture_output=True)
    report = checks.run_checks(model("puma560"), states=30, loop_seconds=0.3, generated=out)
    assert report.passed, [c for c in report.checks if not c.passed]
    proc = subprocess.run([*cli, "simulate", model_file, "--subject", "1", "--controller",
                           "sosmc", "--duration", "0.2", "--generated", str(out)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    proc = subprocess.run([*cli, "verify", model_file, "--generated", str(tmp_path / "none")],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "run smcgen generate first" in proc.stderr


def test_the_api_simulates_like_the_command_line(tmp_path: Path) -> None:
    """api.simulate is `smcgen simulate --json`, figure for figure, on the same folder; run from
    another folder as deployed."""
    import json

    from smcgen.derive.errors import ModelError

    from smcgen import api

    out = api.generate("puma560", tmp_path / "gen")
    table = api.simulate("puma560", out, subjects="1", duration=0.2)
    proc = subprocess.run([sys.executable, "-m", "smcgen.cli", "simulate",
                           str(ROOT / "models" / "puma560.toml"), "--subject", "1",
                           "--duration", "0.2", "--generated", str(out), "--json",
                           str(tmp_path / "cli.json")], capture_output=True, text=True,
                          timeout=600, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert table == json.loads((tmp_path / "cli.json").read_text())
    assert {r["controller"] for r in table["runs"]} >= {"nsotsmc", "sosmc"}
    with pytest.raises(ModelError, match="not a plant"):
        api.simulate("puma560", out, plant="reference")


def test_a_perturbed_reference_fails(monkeypatch: pytest.MonkeyPatch) -> None:
    m = model("ets_marse")
    # df/dt is judged by the residual of its solve, whose right-hand side comes from here.
    original = PinocchioDynamics.drnea_dt
    monkeypatch.setattr(PinocchioDynamics, "drnea_dt",
                        lambda self, q, qd, qdd, a: original(self, q, qd, qdd, a) * (1 + 1e-9))
    lib = checks.load(m)
    kernel = checks.check_kernels(m, lib, pinocchio("ets_marse"), checks.sample_states(m, 20))
    assert not next(c for c in kernel if c.name.startswith("kernel dfdt")).passed
    assert next(c for c in kernel if c.name.startswith("kernel M0")).passed


def test_a_perturbed_law_fails(monkeypatch: pytest.MonkeyPatch) -> None:
    m = model("ets_marse")
    lib = checks.load(m)
    original = ReferenceController.step

    def step(self, q, ref, qd=None):
        status, tau = original(self, q, ref, qd)
        return status, tau * (1 + 1e-8)

    monkeypatch.setattr(ReferenceController, "step", step)
    result = checks.check_steps(m, lib, pinocchio("ets_marse"), "nsotsmc", 20)
    assert not result[0].passed


def test_a_perturbed_kernel_fails(tmp_path: Path) -> None:
    """Code generated from a model whose link mass is off by 1e-6 must not pass as ETS-MARSE."""
    text = (ROOT / "models" / "ets_marse.toml").read_text().replace("mass = 0.4", "mass = 0.4000004", 1)
    path = tmp_path / "ets_marse.toml"
    path.write_text(text)
    gen_dir = tmp_path / "generated" / "ets_marse"
    write(generate(load_model(path)).files, gen_dir, "ets_marse")
    bdir = build(load_model(path), generated=gen_dir, build_dir=tmp_path / "build",
                 targets=("smc_ets_marse_shared",))
    import ctypes

    lib = Library("ets_marse", 7, ctypes.CDLL(str(bdir / "libsmc_ets_marse_shared.so")),
                  ctypes.c_double, np.float64, read_layout(gen_dir, "ets_marse"))
    m = model("ets_marse")
    kernel = checks.check_kernels(m, lib, pinocchio("ets_marse"), checks.sample_states(m, 20))
    failed = {c.name.split()[1] for c in kernel if not c.passed}
    assert {"M0", "G0", "f", "dfdt"} <= failed


def test_each_judged_figure_is_printed_in_its_unit_beside_its_tolerance(capsys) -> None:
    """A float row's figure is in encoder counts: it printed in a column that read as N m
    beside a tolerance in counts."""
    from smcgen.verify.checks import Check, Report, print_report

    report = Report("arm")
    report.checks = [Check("nsotsmc float build vs double", 3.2e-3, 0.21, 0.5, "", unit="counts"),
                     Check("kernel M0 vs Pinocchio", 1e-17, 5e-16, 1e-12)]
    report.seconds = 0.1
    print_report(report)
    out = capsys.readouterr().out.splitlines()
    assert "judged" in out[0] and "2.10e-01 counts    5e-01  pass" in out[1]
    assert "5.00e-16 rel    1e-12  pass" in out[2]
    assert [c["unit"] for c in report.to_json()["checks"]] == ["counts", "rel"]


def test_the_ci_recipe_says_what_the_command_line_takes(tmp_path: Path) -> None:
    """Every `smcgen` line of docs/verification.md's CI job parses with the command line's own
    parser, and its first step, run as written on a folder generate wrote, passes."""
    import re
    import shlex

    from smcgen.cli import parser

    text = (ROOT / "docs" / "verification.md").read_text()
    recipe = text.split("## In your CI", 1)[1].split("```yaml", 1)[1].split("```", 1)[0]
    lines = [m.group(1) for m in re.finditer(r"- run: smcgen (.+)", recipe)]
    assert [shlex.split(c)[0] for c in lines] == ["generate", "verify", "fuzz", "fuzz"]
    for command in lines:
        parser().parse_args(shlex.split(command))  # argparse exits 2 on an unknown option
    folder = tmp_path / "firmware" / "smcgen"
    args = ["generate", str(ROOT / "models" / "ets_marse.toml"), "--out", str(folder)]
    assert subprocess.run([sys.executable, "-m", "smcgen", *args],
                          capture_output=True).returncode == 0
    check = subprocess.run([sys.executable, "-m", "smcgen", *args, "--check"],
                           capture_output=True, text=True)
    assert check.returncode == 0, check.stdout + check.stderr
