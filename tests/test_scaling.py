"""`smcgen scaling` in small: the generic chain is a valid model and the table is printed."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from smcgen.codegen.generate import generate
from smcgen.derive.model import load_model
from smcgen.verify.bench import c_source_bytes
from smcgen.verify.scaling import generic_chain_toml

from .support import ROOT

pytestmark = pytest.mark.slow  # make test-quick leaves this module out


def test_generic_chains_are_valid_models_with_nothing_vanishing(tmp_path: Path) -> None:
    for n in (3, 12):
        path = tmp_path / f"chain{n}.toml"
        path.write_text(generic_chain_toml(n))
        m = load_model(path)
        assert m.n == n and all(float(j.d) != 0 for j in m.joints)
        assert all(float(j.a) != 0 for j in m.joints[1:])


def test_scaling_prints_a_row_per_chain(tmp_path: Path) -> None:
    out = tmp_path / "scaling.json"
    p = subprocess.run([sys.executable, "-m", "smcgen", "scaling", "--dofs", "2,3", "--no-timing",
                        "--json", str(out)], capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 0, p.stderr
    assert "| 2 |" in p.stdout and "| 3 |" in p.stdout and "growth ~ DOF^p" in p.stdout
    rows = json.loads(out.read_text())["rows"]
    assert rows[1]["flops_ctrl_dyn"] > rows[0]["flops_ctrl_dyn"]
    assert all(r["controller_c_bytes"] < r["all_c_bytes"] for r in rows)
    bad = subprocess.run([sys.executable, "-m", "smcgen", "scaling", "--dofs", "3,x"],
                         capture_output=True, text=True, cwd=ROOT)
    assert bad.returncode == 2 and "--dofs" in bad.stderr and "Traceback" not in bad.stderr


def test_analysis_kernels_grow_like_the_recursion(tmp_path: Path) -> None:
    """Issue 15's size target (every kernel of a 12-joint chain within 400 KiB of C), and the
    class behind it: the kernels printed as loops over a column kernel or built from other
    kernels grow about linearly with the joints, not like the n x n matrices they fill."""
    gens = {}
    for n in (6, 12):
        path = tmp_path / f"chain{n}.toml"
        path.write_text(generic_chain_toml(n))
        gens[n] = generate(load_model(path))
    assert c_source_bytes(gens[12]) <= 400 * 1024
    for kernel in ("C0", "dC0dt", "dM0dt", "f"):
        size = {n: len(g.files[f"chain{n}_{kernel}.c"].encode()) for n, g in gens.items()}
        assert size[12] < 2.6 * size[6], (kernel, size)  # 2x is linear, 4x quadratic
