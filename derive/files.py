"""Reading a file the user names: a regular file of bounded size, as UTF-8 text.

Every reader of user input (model, scenario, URDF, trajectory and recording CSVs) goes through
here, so a FIFO, a device, /dev/zero or a huge file is refused before anything blocks or fills
memory, and any defect is a `ModelError` naming the file.
"""

from __future__ import annotations

import os
import stat

from .errors import ModelError

MiB = 1 << 20
MAX_CSV_BYTES = 512 * MiB  # hours of samples at kHz: a larger CSV is no trajectory or recording


def read_bytes(file: str, limit: int, what: str) -> bytes:
    """The bytes of the regular file `file`, at most `limit` of them (`what` names the kind
    of file in the message: 'a model file')."""
    try:
        info = os.stat(file)
        if not stat.S_ISREG(info.st_mode):
            raise ModelError(file, "(file)", "not a regular file")
        if info.st_size > limit:
            raise ModelError(file, "(file)", f"{info.st_size} bytes: larger than {what} can be "
                             f"({limit} bytes)")
        with open(file, "rb") as fh:
            data = fh.read(limit + 1)
    except OSError as exc:
        raise ModelError(file, "(file)", exc.strerror or str(exc)) from None
    if len(data) > limit:
        raise ModelError(file, "(file)", f"larger than {what} can be ({limit} bytes)")
    return data


def read_text(file: str, limit: int, what: str) -> str:
    """The file as UTF-8 text; a byte-order mark (spreadsheets write one) is dropped."""
    data = read_bytes(file, limit, what)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ModelError(file, "(file)", f"not UTF-8 text (byte {exc.start})") from None
