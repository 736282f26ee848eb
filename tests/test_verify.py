"""`smcgen verify` passes on every model, and its checks can fail."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from smcgen.codegen.generate import generate, write
from smcgen.derive.model import load_model
from smcgen.verify import checks
from smcgen.verify.pinocchio_model import PinocchioDynamics
from smcgen.verify.reference import ReferenceController
from smcgen.verify.runtime import Library, build

from .support import FIGURES, ROOT, model, pinocchio


@pytest.mark.parametrize("name", ["ets_marse", "puma560"])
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


def test_cli_json_and_exit_code(tmp_path: Path) -> None:
    out = tmp_path / "verify.json"
    proc = subprocess.run([sys.executable, "-m", "smcgen.cli", "verify",
                           str(ROOT / "models" / "ets_marse.toml"), "--states", "50",
                           "--json", str(out)], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    data = json.loads(out.read_text())
    assert data["passed"] is True
    assert {"name", "max_abs_err", "max_rel_err", "tol", "passed"} <= set(data["checks"][0])
    assert "passed, 0 failed" in proc.stdout


def test_a_perturbed_reference_fails(monkeypatch: pytest.MonkeyPatch) -> None:
    m = model("ets_marse")
    original = PinocchioDynamics.dfdt
    monkeypatch.setattr(PinocchioDynamics, "dfdt",
                        lambda self, q, qd, qdd: original(self, q, qd, qdd) * (1 + 1e-9))
    lib = checks.load(m.name, m.n)
    kernel = checks.check_kernels(m, lib, pinocchio("ets_marse"), checks.sample_states(m, 20))
    assert not next(c for c in kernel if c.name.startswith("kernel dfdt")).passed
    assert next(c for c in kernel if c.name.startswith("kernel M0")).passed


def test_a_perturbed_law_fails(monkeypatch: pytest.MonkeyPatch) -> None:
    m = model("ets_marse")
    lib = checks.load(m.name, m.n)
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
    write(generate(load_model(path)), gen_dir)
    bdir = build("ets_marse", generated=gen_dir, build_dir=tmp_path / "build",
                 targets=("smc_ets_marse_shared",))
    import ctypes

    lib = Library("ets_marse", 7, ctypes.CDLL(str(bdir / "libsmc_ets_marse_shared.so")),
                  ctypes.c_double, np.float64)
    m = model("ets_marse")
    kernel = checks.check_kernels(m, lib, pinocchio("ets_marse"), checks.sample_states(m, 20))
    failed = {c.name.split()[1] for c in kernel if not c.passed}
    assert {"M0", "G0", "f", "dfdt"} <= failed
