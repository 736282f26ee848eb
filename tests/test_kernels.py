"""The kernel registry (derive/kernels.py) is the one description every stage reads: the
derivation, the C back end's composed kernels, the layout file of every generated folder and
verify's Pinocchio references agree with it."""

from __future__ import annotations

import json

import numpy as np
import pytest
from smcgen.codegen.c.backend import COMPOSE, EIGEN_TYPES
from smcgen.derive.kernels import FORMS, KERNELS, SHAPES, of_form
from smcgen.verify.checks import references

from .support import ROOT, model, pinocchio


def test_every_kernel_is_described_once_and_completely() -> None:
    for name, spec in KERNELS.items():
        assert spec.name == name and spec.form in FORMS and spec.shape in SHAPES
        assert set(spec.inputs) <= {"q", "qd", "qdd"} and spec.doc
        assert (spec.form == "composed") == bool(spec.calls)
        for callee in spec.calls:  # composed from printed kernels only
            assert KERNELS[callee].form != "composed"
    assert set(COMPOSE) == set(of_form("composed"))
    assert set(EIGEN_TYPES) == set(SHAPES)


@pytest.mark.parametrize("name", ["ets_marse", "puma560", "stanford"])
def test_every_kernel_has_a_pinocchio_reference_of_its_size(name: str) -> None:
    m = model(name)
    rng = np.random.default_rng(2)
    q, qd, qdd = rng.uniform(m.q_min, m.q_max), rng.normal(size=m.n), rng.normal(size=m.n)
    want = references(m, pinocchio(name), q, qd, qdd)
    assert set(want) == set(KERNELS)
    for k, spec in KERNELS.items():
        assert want[k].size == spec.size(m.n, len(m.frame_names)), k


@pytest.mark.parametrize("name", ["ets_marse", "puma560", "stanford"])
def test_the_layout_file_records_the_registry(name: str) -> None:
    m = model(name)
    layout = json.loads((ROOT / "generated" / name / f"{name}_layout.json").read_text())
    assert list(layout["kernels"]) == list(KERNELS)  # the folders hold every kernel
    for k, entry in layout["kernels"].items():
        spec = KERNELS[k]
        assert tuple(entry["inputs"]) == spec.inputs
        assert entry["out"] == spec.size(m.n, len(m.frame_names))
