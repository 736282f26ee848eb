"""verify/essential.py: the MISRA rules cppcheck 2.10 misses (5.5 per configuration, 10.1, 10.3
Boolean, 13.5, 14.4, 16.3), held on every generated folder in both precisions and on every controller a law set
gives, and shown to find each rule in a planted source."""

from __future__ import annotations

from pathlib import Path

import pytest
from smcgen.codegen.generate import generate
from smcgen.fileio.folder import write
from smcgen.verify import essential

from .support import ROOT, with_laws

PRECISIONS = ((), ("-DSMC_USE_FLOAT",))


@pytest.mark.parametrize("robot", ["ets_marse", "puma560", "stanford"])
@pytest.mark.parametrize("defines", PRECISIONS)
def test_generated_folders_meet_the_rules(robot: str, defines: tuple[str, ...]) -> None:
    found = essential.check_folder(ROOT / "generated" / robot, defines)
    assert not found, "\n".join(f"{f.file}:{f.line} rule {f.rule}" for f in found)


@pytest.mark.parametrize("laws", [("computed_torque",), ("teach",), ("sosmc", "teach")])
def test_every_law_set_meets_the_rules(laws: tuple[str, ...], tmp_path: Path) -> None:
    """The template's branches for torque-only and mixed sets are other C than the folders'."""
    folder = tmp_path / "ets_marse"
    write(generate(with_laws("ets_marse", laws, tmp_path / "m"), kernels="controller").files,
          folder, "ets_marse")
    assert not essential.check_folder(folder)


PLANTED = {
    "10.1": ["int f(int a) { return !a ? 1 : 0; }",                   # ! on a number
             "bool f(bool a, bool b) { a &= b; return a; }",          # bitwise on Booleans
             "int f(int a) { return a << 2; }",                       # shift of a signed value
             "int f(int a, int b) { return (a && b) ? 1 : 0; }",      # && on numbers
             "int f(bool a) { return a + 1; }",                       # arithmetic on a Boolean
             "int f(const int *p) { return p ? 1 : 0; }"],            # ?: on a pointer
    "10.3": ["bool f(void) { bool b = 1; return b; }",                # a number into a Boolean
             "int f(int a) { int b; b = (a > 0); return b; }"],       # a Boolean into a number
    "13.5": ["static int g(int *x) { *x = 1; return 1; }\n"
             "bool f(bool a) { int x; return a || (g(&x) > 0); }",    # a write on the right
             "bool f(bool a, int i) { return a && (++i > 2); }",
             "bool f(bool a, double x) { return a && (sqrt(x) > 1.0); }"],  # errno
    "14.4": ["int f(int a) { if (a) { return 1; } return 0; }",
             "int f(const int *p) { while (p) { return 1; } return 0; }"],
    "5.5": ["int area(int w);\n#define area(w) ((w) * 2)\nint f(void) { return area(3); }"],
    "16.3": ["int f(int a) { switch (a) { case 1: return 2; default: break; } return 0; }",
             "int f(int a) { int b = 0; switch (a) { case 1: b = 1; default: b = 2; break; }"
             " return b; }"],
}
CLEAN = """static bool pure(const int *x) { return x[0] > 0; }
int f(const int *p, int a, unsigned u) {
  bool ok = (p != NULL) && pure(p);
  ok = pure(p) && ok;
  switch (a) { case 1: case 2: a = 3; break; default: a = 0; break; }
  if (ok && ((u >> 3U) != 0U) && (u << 2) > 1U) { return a; }
  return ok ? 1 : 0;
}
"""


def _source(tmp_path: Path, body: str) -> Path:
    src = tmp_path / "planted.c"
    src.write_text("#include <math.h>\n#include <stdbool.h>\n#include <stddef.h>\n" + body + "\n")
    return src


@pytest.mark.parametrize("rule,body", [(r, b) for r, bodies in PLANTED.items() for b in bodies])
def test_a_planted_source_is_found_under_its_rule(rule: str, body: str, tmp_path: Path) -> None:
    found = essential.check_source(_source(tmp_path, body), tmp_path)
    assert rule in {f.rule for f in found}, (body, found)
    assert all(f.file == "planted.c" and f.line >= 4 for f in found)


def test_a_clean_source_has_no_finding(tmp_path: Path) -> None:
    assert essential.check_source(_source(tmp_path, CLEAN), tmp_path) == []
