"""Where smcgen writes: every output goes through fileio.atomic.replacing, which follows a link,
writes into a device or FIFO instead of replacing it, and refuses a folder; `smcgen cache
--clear` removes smcgen's own folders of the cache and nothing else (issue: the red team's
data-loss findings, as a class)."""

from __future__ import annotations

import os
import stat
import subprocess
import sys
import threading
from pathlib import Path

import pytest
from smcgen.derive.errors import ModelError
from smcgen.fileio.atomic import replace_file, replacing

from smcgen import paths


def test_a_link_is_followed_and_kept(tmp_path: Path) -> None:
    target = tmp_path / "real.json"
    target.write_text("old")
    link = tmp_path / "link.json"
    link.symlink_to(target)
    replace_file(link, "new")
    assert link.is_symlink() and target.read_text() == "new"
    dangling = tmp_path / "dangling.json"
    dangling.symlink_to(tmp_path / "made.json")
    replace_file(dangling, "x")
    assert dangling.is_symlink() and (tmp_path / "made.json").read_text() == "x"


def test_a_device_is_written_into_never_replaced() -> None:
    before = os.stat("/dev/null")
    replace_file(Path("/dev/null"), "discarded")
    with replacing(Path("/dev/null")) as tmp:  # the path a compiler or pyarrow writes
        tmp.write_bytes(b"also discarded")
    after = os.stat("/dev/null")
    assert stat.S_ISCHR(after.st_mode) and after.st_rdev == before.st_rdev


def test_a_fifo_receives_the_content_and_stays_a_fifo(tmp_path: Path) -> None:
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got: list[bytes] = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_bytes()))
    reader.start()
    replace_file(fifo, "through the pipe")
    reader.join(timeout=10)
    assert got == [b"through the pipe"] and stat.S_ISFIFO(os.stat(fifo).st_mode)


def test_a_folder_is_refused_by_name(tmp_path: Path) -> None:
    with pytest.raises(ModelError, match="is a folder"):
        replace_file(tmp_path, "x")


def test_cache_clear_removes_only_smcgens_folders(tmp_path: Path) -> None:
    cache = tmp_path / "mine"
    (cache / "build" / "x").mkdir(parents=True)
    (cache / "notes.txt").parent.mkdir(exist_ok=True)
    (cache / "notes.txt").write_text("the user's")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "keep").write_text("k")
    (cache / "sim").symlink_to(elsewhere)
    env = {**os.environ, "SMCGEN_CACHE_DIR": str(cache)}
    p = subprocess.run([sys.executable, "-m", "smcgen", "cache", "--clear"], env=env,
                       capture_output=True, text=True, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert not (cache / "build").exists() and not (cache / "sim").exists()
    assert (cache / "notes.txt").read_text() == "the user's" and (elsewhere / "keep").exists()
    assert "kept what smcgen did not put there (notes.txt)" in p.stdout
    # pointed at the current folder, as the red team did: nothing of it goes
    p = subprocess.run([sys.executable, "-m", "smcgen", "cache", "--clear"],
                       env={**os.environ, "SMCGEN_CACHE_DIR": "."}, capture_output=True,
                       text=True, cwd=elsewhere)
    assert p.returncode == 0 and (elsewhere / "keep").read_text() == "k"


def test_every_cache_user_goes_through_cache_part() -> None:
    """The cache's contents are named in one place (paths.CACHE_PARTS)."""
    root = Path(paths.__file__).resolve().parent.parent
    users = [p for p in root.rglob("*.py") if ".venv" not in p.parts and "tests" not in p.parts
             and p.name != "paths.py" and "cache_dir() /" in p.read_text()]
    assert not users, users
