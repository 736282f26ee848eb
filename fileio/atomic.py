"""Writing a file whole: beside its target, then renamed over it, with the mode the umask
gives (or the replaced file's). Every file smcgen writes goes through `replacing`: generated
code, model files, trajectories, campaign rows, compiled libraries."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from smcgen.derive.errors import ModelError


def _umask() -> int:
    """The process's umask, read without changing it where Linux tells it."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _final_mode(tmp: Path, path: Path) -> int:
    """The mode a replaced file gets: the old file's where there was one (--force keeps a 0644
    file 0644), else what creating it would give under the umask (mkstemp's is 0600)."""
    try:
        return os.stat(path).st_mode & 0o7777
    except OSError:
        executable = os.stat(tmp).st_mode & 0o100
        return (0o777 if executable else 0o666) & ~_umask()


def _target(path: Path) -> tuple[Path, bool]:
    """Where writing `path` lands, and whether it is a stream rather than a file to replace. A
    symbolic link is followed (its target is replaced, the link kept); a device or a FIFO
    (/dev/null, /dev/stdout, a pipe) is written into, never replaced by a regular file; a
    folder is refused."""
    import stat

    target = Path(os.path.realpath(path)) if path.is_symlink() else path
    try:
        mode = os.stat(target).st_mode
    except OSError:
        return target, False
    if stat.S_ISDIR(mode):
        raise ModelError(str(path), "(output)", "is a folder, not a file")
    return target, not stat.S_ISREG(mode)


@contextmanager
def replacing(path: Path) -> Iterator[Path]:
    """A temporary name beside `path` to write (by any writer: a compiler, pyarrow), renamed
    over `path` when the block ends and removed if it fails: the file is old or new, never
    half, and two processes replacing it at once both leave a whole file. The result has the
    mode the old file had, or the umask's; missing folders are made; a write that fails (a full
    disk) is a `ModelError` naming `path`, not the temporary name. A link is followed, and a
    device or FIFO written into (see `_target`)."""
    path, stream = _target(path)
    if stream:
        with _streamed(path) as tmp:
            yield tmp
        return
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        raise ModelError(str(path), "(output)", exc.strerror or str(exc)) from None
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, _final_mode(Path(tmp), path))
        os.replace(tmp, path)
    except OSError as exc:  # a full disk, a quota: named as the file the user asked for
        Path(tmp).unlink(missing_ok=True)
        raise ModelError(str(path), "(output)", exc.strerror or str(exc)) from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


@contextmanager
def _streamed(path: Path) -> Iterator[Path]:
    """For a device or FIFO: the writer writes a temporary file, which is then copied into it."""
    fd, tmp = tempfile.mkstemp(prefix="smcgen-", suffix=".tmp")
    os.close(fd)
    try:
        yield Path(tmp)
        with open(tmp, "rb") as src, open(path, "wb") as dst:
            while chunk := src.read(1 << 20):
                dst.write(chunk)
    except OSError as exc:
        raise ModelError(str(path), "(output)", exc.strerror or str(exc)) from None
    finally:
        Path(tmp).unlink(missing_ok=True)


def replace_file(path: Path, content: str) -> None:
    """Write `content` to `path` (its folders made) through `replacing`."""
    with replacing(path) as tmp:
        tmp.write_text(content, encoding="utf-8", newline="")
