"""Lines of generated C and C++ kept within 100 columns.

A long line is broken at spaces, which in the generated code only ever separate tokens (around
binary operators, after commas, inside comments): breaking there cannot change what the
compiler reads. Preprocessor lines are left whole (a break would need a backslash).
"""

from __future__ import annotations

WIDTH = 100


def wrap_line(line: str, width: int = WIDTH) -> list[str]:
    if len(line) <= width or line.lstrip().startswith("#"):
        return [line]
    indent = len(line) - len(line.lstrip())
    cont = " " * (indent + 4)
    out, rest, prefix = [], line, ""
    while len(prefix) + len(rest) > width:
        limit = width - len(prefix)
        cut = rest.rfind(" ", indent + 1 if not out else 1, limit + 1)
        if cut <= 0:
            break  # one token longer than the line: leave it
        out.append(prefix + rest[:cut].rstrip())
        rest, prefix = rest[cut:].lstrip(), cont
    out.append(prefix + rest)
    return out


def wrap_source(text: str, width: int = WIDTH) -> str:
    lines = [piece for line in text.split("\n") for piece in wrap_line(line, width)]
    return "\n".join(lines)
