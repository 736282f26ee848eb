"""MISRA C:2012 on a generated folder, by cppcheck's misra addon, against the deviation record
(`misra_deviations.md` beside this file, also a page of the docs): a rule found that the record
does not list is a finding.

cppcheck's coverage of each rule is its own (it implements most of the decidable ones); the record
says what it found and why each is accepted, not that the rules it cannot check are met: the
compliance matrix (docs/misra.md) says how each rule is met, and verify/essential.py checks the
rules cppcheck 2.10 misses. cppcheck's findings outside MISRA are findings too, held to the same
record."""

from __future__ import annotations

import re
import shutil
import subprocess
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

RECORD = Path(__file__).with_name("misra_deviations.md")
# A row: a MISRA rule and its category, or one of cppcheck's own checks (category "cppcheck").
_ROW = re.compile(r"^\|\s*(\d+\.\d+|[a-z][A-Za-z0-9_]*)\s*\|\s*"
                  r"(mandatory|required|advisory|cppcheck)\s*\|([^|]*)\|(.*)\|\s*$")
# A finding: the addon's rule number, or the id of any other check cppcheck reports (uninitvar,
# the addon's evidence for mandatory rule 9.1, among them): kept, never dropped.
_FINDING = re.compile(r"^(.*?)\|(\d+)\|(?:misra-c2012-)?([A-Za-z0-9_.]+)$")


@dataclass(frozen=True)
class Deviation:
    rule: str
    category: str
    where: str
    reason: str


@dataclass(frozen=True)
class Finding:
    file: str
    line: int
    rule: str


def available() -> bool:
    if shutil.which("cppcheck") is None:
        return False
    run = subprocess.run(["cppcheck", "--addon=misra", "--version"], capture_output=True,
                         text=True, check=False)
    return run.returncode == 0


def record(path: Path = RECORD) -> dict[str, Deviation]:
    out = {}
    for line in path.read_text().splitlines():
        m = _ROW.match(line)
        if m:
            out[m.group(1)] = Deviation(m.group(1), m.group(2), m.group(3).strip(),
                                        m.group(4).strip())
    return out


def findings(folder: Path, work: Path, defines: tuple[str, ...] = ()) -> list[Finding]:
    """Every MISRA finding of cppcheck on the folder's sources (and the header they include)."""
    work.mkdir(parents=True, exist_ok=True)
    sources = sorted(str(p) for p in folder.glob("*.c"))
    run = subprocess.run(["cppcheck", "--addon=misra", "--std=c99", "-q", f"-I{folder}",
                          f"--cppcheck-build-dir={work}", *defines,
                          "--template={file}|{line}|{id}", *sources],
                         capture_output=True, text=True, check=False, timeout=600)
    if run.returncode != 0:
        raise RuntimeError(f"cppcheck failed on {folder}: {run.stderr[-2000:]}")
    out = []
    for line in run.stderr.splitlines():
        m = _FINDING.match(line.strip())
        if m:
            out.append(Finding(Path(m.group(1)).name, int(m.group(2)), m.group(3)))
    return out


def unrecorded(found: list[Finding], deviations: dict[str, Deviation]) -> list[Finding]:
    return [f for f in found if f.rule not in deviations]


def counts(found: list[Finding]) -> Counter:
    return Counter(f.rule for f in found)
