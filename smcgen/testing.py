"""Assertions for a user's own test suite: their committed generated folder is current and
equivalent to the model.

    from smcgen.testing import assert_current, assert_equivalent

    def test_generated_code_is_current():
        assert_current("models/my_arm.toml", "firmware/gen")

    def test_generated_code_is_equivalent():
        assert_equivalent("models/my_arm.toml", "firmware/gen", states=200)
"""

from __future__ import annotations

from pathlib import Path

from smcgen import api


def assert_current(model: api.ModelLike, folder: str | Path) -> None:
    """Fail, with the diff and the command that regenerates it, unless `folder` holds exactly
    what `smcgen generate` writes for `model` now (byte for byte, stray files included)."""
    diff = api.check(model, folder)
    if diff:
        raise AssertionError(f"{folder} is stale for {model}: regenerate it "
                             f"(smcgen generate {model} --out {folder})\n{diff[:20000]}")


def assert_equivalent(model: api.ModelLike, folder: str | Path, states: int = 200,
                      loop_seconds: float | None = 1.0) -> None:
    """Fail, naming each failed check with its figure and tolerance, unless `smcgen verify`
    passes on `folder` for `model`: every kernel against Pinocchio, every law's step and
    closed loop against the reference, at `states` random states and `loop_seconds` of loop
    (None: the scenario's whole exercise)."""
    report = api.verify(model, folder, states=states, loop_seconds=loop_seconds)
    failed = [c for c in report["checks"] if not c["passed"]]
    if failed:
        lines = [f"{c['name']}: {c['max_rel_err']:.3g} > {c['tol']:g} ({c['detail']})"
                 for c in failed]
        raise AssertionError(f"{folder} is not equivalent to {model}:\n" + "\n".join(lines))
