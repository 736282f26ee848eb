"""bindings/toolchain.py: what a failed build says (one line naming the file and line)."""

from __future__ import annotations

from pathlib import Path

import pytest
from smcgen.bindings.toolchain import build_errors, run_build
from smcgen.derive.errors import ModelError

GCC = """\
In file included from /x/arm_controller.c:3:
/x/arm_controller.c: In function 'law_pid':
/x/arm_controller.c:512:17: error: 'thing' undeclared (first use in this function)
/x/arm_controller.c:512:17: note: each undeclared identifier is reported only once
/x/arm.h:40:1: error: unknown type name 'reel'
cc1: all warnings being treated as errors
/usr/bin/ld: /tmp/cc.o: in function `main':
main.c:(.text+0x1d): undefined reference to `arm_step'
collect2: error: ld returned 1 exit status
"""


def test_compiler_and_linker_errors_are_read_in_order() -> None:
    assert build_errors(GCC) == [
        ("/x/arm_controller.c:512:17", "'thing' undeclared (first use in this function)"),
        ("/x/arm.h:40:1", "unknown type name 'reel'"),
        ("main.c:(.text+0x1d)", "undefined reference to `arm_step'"),
        ("collect2", "ld returned 1 exit status")]


def test_a_failed_build_is_one_model_error_naming_the_first_error(tmp_path: Path) -> None:
    src = tmp_path / "bad.c"
    src.write_text("int f(void) { return missing; }\n")
    with pytest.raises(ModelError) as info:
        run_build(["gcc", "-c", str(src), "-o", str(tmp_path / "bad.o")], "bad.c")
    assert info.value.file == f"{src}:1:22" and "'missing' undeclared" in info.value.reason
    assert "gcc -c" not in str(info.value)  # not the command line


def test_a_compiler_that_is_not_there_is_named() -> None:
    with pytest.raises(ModelError, match="cannot run it"):
        run_build(["no-such-cc-smcgen", "-c", "x.c"], "x.c")


def test_a_datasheet_says_what_this_machine_could_not_measure() -> None:
    """A target without its toolchain was dropped from the sheet without a word."""
    from smcgen.verify.datasheet import Datasheet, markdown

    text = markdown(Datasheet("arm", ["nsotsmc"], [], not_measured=[
        "rv32imafc (no riscv64-unknown-elf-gcc or qemu-system-riscv32: run ./setup.sh)"]))
    assert "Not measured on this machine: rv32imafc (no riscv64-unknown-elf-gcc" in text
