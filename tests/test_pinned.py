"""smcgen/pinned.py: the environment an optimiser's or a fit's command runs in, and the child
that carries an API call there. (That it makes the files identical under other kernels is
tests/test_determinism.py's, in the slow tier.)"""

from __future__ import annotations

import os
import platform
import sys

import pytest
from smcgen.derive.errors import ModelError

from smcgen import pinned

from .support import smcgen

X86 = platform.machine().lower() in ("x86_64", "amd64")


def test_the_environment_pins_every_library_and_keeps_the_rest() -> None:
    env = pinned.environment({"PATH": "/bin", "OPENBLAS_NUM_THREADS": "8",
                              "NPY_ENABLE_CPU_FEATURES": "X86_V4",
                              "GLIBC_TUNABLES": "glibc.malloc.arena_max=2:glibc.cpu.hwcaps=-SSE2"})
    assert env["PATH"] == "/bin" and env["OPENBLAS_NUM_THREADS"] == "1"
    assert env["MKL_CBWR"] == "COMPATIBLE" and "NPY_ENABLE_CPU_FEATURES" not in env
    from numpy._core._multiarray_umath import __cpu_dispatch__

    assert env["NPY_DISABLE_CPU_FEATURES"].split() == list(__cpu_dispatch__)
    assert pinned.is_pinned(env) and not pinned.is_pinned({})
    if X86 and sys.platform.startswith("linux"):
        assert env["OPENBLAS_CORETYPE"] == "Prescott"
        assert env["GLIBC_TUNABLES"] == ("glibc.malloc.arena_max=2:"
                                         "glibc.cpu.hwcaps=-AVX,-AVX2,-FMA,-FMA4,-AVX512F")


def _shout_and_return(x: int) -> dict[str, str | None]:
    print("a line on standard output", flush=True)
    os.write(1, b"and one from C's level\n")
    return {"x": str(x), "core": os.environ.get("OPENBLAS_CORETYPE"),
            "marker": os.environ.get(pinned.MARKER)}


def _refuse() -> None:
    raise ModelError("data.csv", "tau_shoulder", "not a number")


def test_a_call_runs_in_a_pinned_child_and_returns_its_result() -> None:
    if pinned.is_pinned(os.environ):
        pytest.skip("this process is pinned already: the call runs here")
    out = pinned.call(_shout_and_return, 7)  # prints do not reach the result's channel
    assert out["x"] == "7" and out["marker"] == "1"
    assert out["core"] == ("Prescott" if X86 else None)


def test_a_calls_error_comes_back_whole() -> None:
    with pytest.raises(ModelError) as exc:
        pinned.call(_refuse)
    assert (exc.value.file, exc.value.field) == ("data.csv", "tau_shoulder")


def test_a_pinned_command_keeps_the_one_line_error_and_exit_code(tmp_path) -> None:
    p = smcgen("identify", "ets_marse", str(tmp_path / "missing.csv"), "-o",
               str(tmp_path / "out.toml"))
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "missing.csv" in p.stderr
    assert "Traceback" not in p.stderr and not (tmp_path / "out.toml").exists()


def test_a_plant_that_diverges_ends_any_command_in_one_line(monkeypatch, capsys, tmp_path) -> None:
    """record, teach and faults ended in a traceback where a plant diverged; every command
    now says so in one line, exit 1, with nothing written."""
    from smcgen.simulate.loop import PlantDiverged

    from smcgen import cli
    from smcgen.commands import identification

    def diverging(args):
        raise PlantDiverged("nsotsmc", 0.25)

    monkeypatch.setattr(identification, "cmd_record", diverging)
    monkeypatch.setenv(pinned.MARKER, "1")  # run here, not in a pinned child
    out = tmp_path / "data.csv"
    code = cli.main(["record", "ets_marse", str(tmp_path / "traj.csv"), "-o", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1 and len(err) == 1 and "diverged at t = 0.2500 s" in err[0]
    assert not out.exists()
