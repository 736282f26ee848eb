"""The repository stands alone: nothing committed points outside it."""

from __future__ import annotations

import re
import subprocess

from .support import ROOT

# A user's clone has neither the design folder beside the repository nor this machine's paths.
OUTSIDE = re.compile(r"\.\./shared|shared/(reference|paper)|DESIGN\.md|/work/|/root/|/home/")


def test_no_committed_file_points_outside_the_repository() -> None:
    files = subprocess.run(["git", "ls-files"], cwd=ROOT, check=True, capture_output=True,
                           text=True).stdout.split()
    hits = []
    for name in files:
        path = ROOT / name
        if name == "tests/test_repository.py" or not path.is_file():
            continue
        try:
            text = path.read_text()
        except UnicodeDecodeError:
            continue
        hits += [f"{name}:{i + 1}: {line.strip()}" for i, line in enumerate(text.splitlines())
                 if OUTSIDE.search(line)]
    assert not hits, "\n".join(hits)


def test_docs_the_readme_points_to_exist() -> None:
    readme = (ROOT / "README.md").read_text()
    for target in re.findall(r"\]\((docs/[^)#]+)", readme):
        assert (ROOT / target).is_file(), target
