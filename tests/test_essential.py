"""verify/essential.py: the MISRA rules cppcheck 2.10 misses (5.5 per configuration, 10.1, 10.3
Boolean, 13.5, 14.4, 16.3), held on every generated folder in both precisions and on every controller a law set
gives, and shown to find each rule in a planted source."""

from __future__ import annotations

import re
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


def _matrix() -> dict[str, tuple[str, str]]:
    rows = {}
    for line in (ROOT / "docs" / "misra.md").read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split(" | ")]
        if len(cells) == 3 and re.fullmatch(r"(Dir )?\d+\.\d+", cells[0]):
            assert cells[0] not in rows, f"{cells[0]} twice"
            rows[cells[0]] = (cells[1], cells[2])
    return rows


def test_the_compliance_matrix_has_every_guideline_once_and_says_how() -> None:
    """17 directives and 158 rules (MISRA C:2012 with Amendments 1 and 2), numbered without a
    gap; each row's evidence names one of the page's words, the record's rules are marked there,
    and the rules this module checks say so."""
    from smcgen.verify import misra

    rows = _matrix()
    directives = [g for g in rows if g.startswith("Dir ")]
    assert (len(directives), len(rows) - len(directives)) == (17, 158)
    for prefix in ("Dir ", ""):
        chapters: dict[int, list[int]] = {}
        for g in rows:
            if g.startswith("Dir ") == bool(prefix):
                major, minor = map(int, g.removeprefix("Dir ").split("."))
                chapters.setdefault(major, []).append(minor)
        for major, minors in chapters.items():
            assert minors == list(range(1, len(minors) + 1)), (prefix, major, minors)
    words = ("cppcheck", "own", "compiler", "clang-tidy", "Eva", "test", "n/a", "review",
             "deviation")
    for g, (category, how) in rows.items():
        assert category in ("mandatory", "required", "advisory"), g
        assert any(how.startswith(w) or f"; {w}" in how or f"{w} (" in how or f"{w}:" in how
                   for w in words), (g, how)
    for rule, dev in misra.record().items():
        assert dev.category == rows[rule][0], rule
        assert "deviation" in rows[rule][1] or "record" in rows[rule][1], rule
    for rule in ("5.5", "10.1", "10.3", "13.5", "14.4", "16.3"):
        assert "own" in rows[rule][1], rule


def test_the_matrix_credits_cppcheck_only_with_rules_its_addon_implements() -> None:
    import shutil

    addon = next((p for p in (Path("/usr/lib/x86_64-linux-gnu/cppcheck/addons/misra.py"),
                              Path("/usr/share/cppcheck/addons/misra.py")) if p.exists()), None)
    if shutil.which("cppcheck") is None or addon is None:
        pytest.skip("run ./setup.sh (cppcheck)")
    implemented = {m.replace("_", ".") for m in re.findall(r"def misra_(\d+_\d+)\(",
                                                           addon.read_text())}
    credited = {g for g, (_, how) in _matrix().items()
                if not g.startswith("Dir ") and "cppcheck" in (
                    part.strip() for part in how.split(";"))}
    assert len(credited) > 100
    assert credited <= implemented, sorted(credited - implemented)
