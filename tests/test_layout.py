"""The layout manifest, the header and the ctypes binding describe the same memory.

The C compiler is the judge: a program generated from the manifest prints offsetof and sizeof
of every field, for the double and the float build, and the ctypes structures built from the
same manifest must agree byte for byte.
"""

from __future__ import annotations

import ctypes
import subprocess
from pathlib import Path

import pytest
from smcgen.codegen.c import layout
from smcgen.verify.runtime import read_layout, structs_from_layout

from .support import ROOT

_PY_NAMES = {"lambda": "lambda_"}


def _probe_source(robot: str, manifest: dict) -> str:
    lines = ["#include <stddef.h>", "#include <stdio.h>", f'#include "{robot}.h"',
             "int main(void) {"]
    for struct, fields in manifest["structs"].items():
        ctype = f"{robot}_{struct}"
        lines.append(f'  printf("{struct} sizeof %lu\\n", (unsigned long)sizeof({ctype}));')
        for f in fields:
            lines.append(f'  printf("{struct} {f["name"]} %lu\\n", '
                         f'(unsigned long)offsetof({ctype}, {f["name"]}));')
    for name, value in manifest["status"].items():
        lines.append(f'  printf("status {name} %d\\n", (int){robot.upper()}_{name});')
        assert isinstance(value, int)
    lines += [f'  printf("magic %lu\\n", (unsigned long){robot.upper()}_MAGIC);', "  return 0;",
              "}"]
    return "\n".join(lines) + "\n"


def _compiled(robot: str, manifest: dict, tmp: Path, flags: list[str]) -> dict[str, int]:
    src = tmp / "probe.c"
    exe = tmp / f"probe{'_f' if flags else ''}"
    src.write_text(_probe_source(robot, manifest))
    gen = ROOT / "generated" / robot
    subprocess.run(["gcc", "-std=c99", *flags, f"-I{gen}", str(src), "-o", str(exe)], check=True)
    out = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout
    return {" ".join(line.split()[:-1]): int(line.split()[-1]) for line in out.splitlines()}


@pytest.mark.parametrize("precision", ["double", "float"])
def test_ctypes_offsets_match_the_compiler(robot: str, precision: str, tmp_path: Path) -> None:
    manifest = read_layout(ROOT / "generated" / robot, robot)
    real = ctypes.c_float if precision == "float" else ctypes.c_double
    compiled = _compiled(robot, manifest, tmp_path,
                         ["-DSMC_USE_FLOAT"] if precision == "float" else [])
    structs = structs_from_layout(manifest, real)
    for name, fields in manifest["structs"].items():
        cls = structs[name]
        assert ctypes.sizeof(cls) == compiled[f"{name} sizeof"], name
        for f in fields:
            py = _PY_NAMES.get(f["name"], f["name"])
            assert getattr(cls, py).offset == compiled[f"{name} {f['name']}"], (name, f["name"])
    for code, value in manifest["status"].items():
        assert compiled[f"status {code}"] == value, code
    assert compiled["magic"] == manifest["magic"]


def test_manifest_is_the_layout_module(robot: str) -> None:
    manifest = read_layout(ROOT / "generated" / robot, robot)
    assert manifest == layout.manifest(manifest["n"])
