"""The controller's contract (smcgen.contract): consistent in itself, printed as it says, and
spelt nowhere else (tests/contract_guard.py)."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from smcgen import contract

from . import contract_guard
from .support import ROOT

# What the guard reads: every package's sources (the contract itself and the tests excepted:
# a test may well state a code it checks the C against).
EXEMPT = ("contract/", "tests/", "build/")


def _sources() -> list[Path]:
    files = subprocess.run(["git", "ls-files", "*.py"], cwd=ROOT, check=True,
                           capture_output=True, text=True).stdout.split()
    return [ROOT / f for f in files if not f.startswith(EXEMPT)]


def test_no_module_spells_a_status_code_an_estimator_or_the_magic_itself() -> None:
    bad = [v for path in _sources() for v in contract_guard.violations(path)]
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("planted", [
    "ERR_TIMEOUT = -6\n",
    "OK, SATURATED = 0, 1\n",
    "def f(run):\n    return run.status == 1\n",
    "def f(status):\n    return -5 == status\n",
    "ESTIMATORS = ('backward', 'lowpass')\n",
    "CODES = {'backward': 0, 'lowpass': 1}\n",
    "MAGIC = 0x534D4347\n",
])
def test_the_guard_finds_each_kind_of_spelling(planted: str, tmp_path: Path) -> None:
    path = tmp_path / "module.py"
    path.write_text(planted)
    assert contract_guard.violations(path), planted


def test_the_guard_lets_the_contract_be_read() -> None:
    path = ROOT / "simulate" / "loop.py"
    assert "contract" in path.read_text() and not contract_guard.violations(path)


def test_status_codes_are_distinct_and_split_by_sign() -> None:
    values = [v for v, _ in contract.STATUS.values()]
    assert len(set(values)) == len(values)
    computed = {name for name, (v, _) in contract.STATUS.items() if not contract.refused(v)}
    assert computed == {"OK", "SATURATED"}
    assert contract.OK == 0 and contract.SATURATED > 0 > contract.ERR_NONFINITE


def test_estimator_codes_are_the_integers_from_zero() -> None:
    """Eva's harness draws gains.estimator over [min, max] of the codes: no gaps."""
    codes = sorted(v for v, _ in contract.ESTIMATORS.values())
    assert codes == list(range(len(codes)))


def test_no_law_gain_may_take_a_shared_name() -> None:
    shared = {f.name for f in contract.SHARED_FIELDS}
    shared |= {g.name for g in (contract.BLEND_TIME, *contract.APPROACH,
                                *contract.ESTIMATOR_GAINS)}
    assert shared <= contract.RESERVED


def test_the_generated_folder_holds_the_contract_as_it_is() -> None:
    """The header's codes and the layout file are the contract's (generated/ets_marse)."""
    folder = ROOT / "generated" / "ets_marse"
    layout = json.loads((folder / "ets_marse_layout.json").read_text())
    assert layout["status"] == {k: v for k, (v, _) in contract.STATUS.items()}
    assert layout["estimators"] == {k: v for k, (v, _) in contract.ESTIMATORS.items()}
    assert layout["magic"] == contract.MAGIC and layout["magic_busy"] == contract.MAGIC_BUSY
    assert layout["symbol_suffix"] == contract.SYMBOL_SUFFIX
    header = (folder / "ets_marse.h").read_text()
    for name, (value, _) in contract.STATUS.items():
        code = f"({value})" if value < 0 else str(value)
        assert f"#define ETS_MARSE_{name} {code}" in header, name
    for name, (value, _) in contract.ESTIMATORS.items():
        assert f"#define ETS_MARSE_ESTIMATOR_{name.upper()} {value}" in header, name
    gains = [f["name"] for f in layout["structs"]["gains"]]
    assert gains[-len(contract.SHARED_FIELDS):] == [f.name for f in contract.SHARED_FIELDS]
