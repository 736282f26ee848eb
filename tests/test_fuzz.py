"""Fuzzing: hostile model files end in ModelError (never another exception, never executed),
and libFuzzer finds no crash, undefined behaviour or property violation in the generated C.
SMCGEN_FUZZ_EXAMPLES / SMCGEN_FUZZ_SECONDS scale the runs up (`smcgen fuzz` for the C side)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from smcgen.derive.errors import ModelError
from smcgen.derive.model import load_model
from smcgen.verify import fuzz

from .support import ROOT, model

pytestmark = pytest.mark.slow  # make test-quick leaves this module out

BASE = (ROOT / "models" / "ets_marse.toml").read_text()
EXAMPLES = int(os.environ.get("SMCGEN_FUZZ_EXAMPLES", "300"))
SECONDS = int(os.environ.get("SMCGEN_FUZZ_SECONDS", "20"))
ALPHABET = st.characters(codec="utf-8", categories=("L", "N", "P", "S", "Z", "Cc"))
HOSTILE = ['"__import__(\'os\').system(\'touch PWNED\')"', '"().__class__"', '"d_e.__add__"',
           '"open(\'x\')"', '"lambda: 0"', '"9**9**9"', '"1e999"', "nan", "inf", "-inf",
           '"' + "(" * 200 + '"', '"' + "1+" * 500 + '1"', '"\u0430"', '"pi\u200b"', "[[]]", "{}",
           "true", "1979-05-27", '"' + "x" * 10000 + '"']
ODD = ["-0.0", "1e-320", "0x10", '"1_000"', "1_000"]  # valid or not, never a crash


@st.composite
def mutated(draw: st.DrawFn) -> str:
    text = BASE
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["insert", "delete", "value", "truncate"]))
        pos = draw(st.integers(0, len(text)))
        if kind == "insert":
            text = text[:pos] + draw(st.text(ALPHABET, min_size=1, max_size=12)) + text[pos:]
        elif kind == "delete":
            text = text[:pos] + text[pos + draw(st.integers(1, 40)):]
        elif kind == "truncate":
            text = text[:pos]
        else:  # replace the value of one `key = value` line
            lines = text.splitlines()
            idx = [i for i, line in enumerate(lines) if " = " in line]
            i = draw(st.sampled_from(idx)) if idx else 0
            if idx:
                key = lines[i].split(" = ", 1)[0]
                value = draw(st.one_of(st.sampled_from(HOSTILE + ODD),
                                       st.text(ALPHABET, max_size=20).map(repr)))
                lines[i] = f"{key} = {value}"
            text = "\n".join(lines)
    return text


@settings(max_examples=EXAMPLES, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(mutated())
def test_mutated_model_files_fail_cleanly(tmp_path: Path, text: str) -> None:
    path = tmp_path / "m.toml"
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    try:
        load_model(path)
    except ModelError as err:
        assert err.file == str(path) and err.field and err.reason
    assert not (tmp_path / "PWNED").exists() and not Path("PWNED").exists()


@pytest.mark.parametrize("value", HOSTILE)
def test_hostile_values_through_the_cli(tmp_path: Path, value: str) -> None:
    path = tmp_path / "m.toml"
    path.write_text(BASE.replace('d = "d_e"', f"d = {value}", 1))
    out = tmp_path / "gen"
    proc = subprocess.run([sys.executable, "-m", "smcgen.cli", "generate", str(path), "--out",
                           str(out)], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert "joints[2].d" in proc.stderr
    assert not out.exists() and not (tmp_path / "PWNED").exists()


@pytest.mark.skipif(not fuzz.available(), reason="clang with libFuzzer: run ./setup.sh")
@pytest.mark.parametrize("fast_math", [False, True], ids=["O1", "Ofast"])
def test_libfuzzer_on_step_and_kernels(tmp_path: Path, fast_math: bool) -> None:
    exe = fuzz.build_fuzzer(model("ets_marse"), tmp_path, fast_math=fast_math)
    code, tail = fuzz.run_fuzzer(exe, SECONDS // 2, tmp_path / "corpus")
    assert code == 0, tail
    assert "Done" in tail


@pytest.mark.skipif(not fuzz.available(), reason="clang with libFuzzer: run ./setup.sh")
def test_a_crash_input_lands_in_the_work_folder(tmp_path: Path, monkeypatch) -> None:
    """A fuzz target that crashes on its first input: the crash file goes to artifacts/ in the
    work folder, never to the folder the command was started from."""
    import subprocess

    src = tmp_path / "crash.c"
    src.write_text("#include <stdint.h>\n#include <stdlib.h>\n#include <stddef.h>\n"
                   "int LLVMFuzzerTestOneInput(const uint8_t *d, size_t n) "
                   "{ (void)d; (void)n; abort(); }\n")
    exe = tmp_path / "work" / "crash"
    exe.parent.mkdir()
    subprocess.run(["clang", "-fsanitize=fuzzer", str(src), "-o", str(exe)], check=True)
    here = tmp_path / "here"
    here.mkdir()
    monkeypatch.chdir(here)
    code, _ = fuzz.run_fuzzer(exe, 5, tmp_path / "work" / "corpus")
    assert code != 0
    assert not list(here.iterdir())
    assert any(p.name.startswith("crash-") for p in (tmp_path / "work" / "artifacts").iterdir())
