"""Lines of generated C and C++ kept within 100 columns, as a person would break them.

A long line is broken at spaces, which in the generated code only ever separate tokens (around
binary operators, after commas, inside comments): breaking there cannot change what the
compiler reads. Within a block comment the continuation keeps the comment's ` * ` column; code
breaks after a comma where it can (between a declaration's parameters), never after a type
qualifier (`const` stays with its type), and a continuation is aligned after the open
parenthesis it continues, the way clang-format's `AlignAfterOpenBracket` does. Preprocessor
lines are left whole (a break would need a backslash).
"""

from __future__ import annotations

WIDTH = 100
# Words a declaration may not be broken after: the break would part a qualifier from its type.
_STICKY = frozenset(("const", "unsigned", "signed", "static", "struct", "enum", "union",
                     "volatile", "restrict", "inline", "extern", "long", "short", "return"))


def _comment_prefix(line: str, in_comment: bool) -> str | None:
    """The continuation prefix of a line that is (or starts) a block comment, else None."""
    stripped = line.lstrip()
    indent = line[:len(line) - len(stripped)]
    if stripped.startswith("/*"):
        return indent + " * "
    if in_comment and stripped.startswith("*"):
        return indent + "* "
    if in_comment:
        return indent + " * "
    return None


def _code_prefix(head: str, indent: int) -> str:
    """Align after the innermost parenthesis `head` (the line up to its first break) leaves
    open, if it is not too far right; else indent by four."""
    stack: list[int] = []
    for i, ch in enumerate(head):
        if ch == "(":
            stack.append(i)
        elif ch == ")" and stack:
            stack.pop()
    if stack and stack[-1] + 1 <= WIDTH // 2:
        return " " * (stack[-1] + 1)
    return " " * (indent + 4)


def _cuts(text: str, lo: int, hi: int, code: bool) -> int:
    """The rightmost safe break in text[lo:hi+1] (a space), in code preferring one after a
    comma between the outermost parentheses' items (a declaration's parameters, not the
    arguments of a call inside a condition); -1 if there is none."""
    depth, depths = 0, []
    for ch in text:
        depth += (ch == "(") - (ch == ")")
        depths.append(depth)
    best = -1
    for i in range(min(hi, len(text) - 1), lo - 1, -1):
        if text[i] != " " or text[i + 1:].strip() == "*/":  # a comment's end stays on its line
            continue
        if code:
            word = text[:i].rstrip().rsplit(" ", 1)[-1].lstrip("(*")
            if word in _STICKY:
                continue
            if text[:i].rstrip().endswith(",") and depths[i] <= 1:
                return i
        if best < 0:
            best = i
    return best


def wrap_line(line: str, width: int = WIDTH, in_comment: bool = False) -> list[str]:
    if len(line) <= width or line.lstrip().startswith("#"):
        return [line]
    indent = len(line) - len(line.lstrip())
    comment = _comment_prefix(line, in_comment)
    cont = comment
    out, rest, prefix = [], line, ""
    while len(prefix) + len(rest) > width:
        limit = width - len(prefix)
        cut = _cuts(rest, indent + 1 if not out else 1, limit, code=comment is None)
        if cut <= 0:
            break  # one token longer than the line: leave it
        if cont is None:  # code: every continuation aligned as the first break decides
            trailing = rest.find("/*")  # a comment after code: continue under its text
            cont = (" " * (trailing + 3) if 0 < trailing < cut
                    else _code_prefix(rest[:cut], indent))
        out.append(prefix + rest[:cut].rstrip())
        rest, prefix = rest[cut:].lstrip(), cont
    out.append(prefix + rest)
    return out


def wrap_source(text: str, width: int = WIDTH) -> str:
    return wrapped_lines(text, width)[0]


def wrapped_lines(text: str, width: int = WIDTH) -> tuple[str, list[int]]:
    """The wrapped text, and for each of its lines the index of the input line it came from
    (so a compiler's line number in the output can be traced to where the input came from)."""
    lines: list[str] = []
    origin: list[int] = []
    in_comment = False
    for k, line in enumerate(text.split("\n")):
        pieces = wrap_line(line, width, in_comment)
        lines.extend(pieces)
        origin.extend([k] * len(pieces))
        # whether the next line starts inside a block comment
        opened, closed = line.rfind("/*"), line.rfind("*/")
        if opened > closed:
            in_comment = True
        elif closed >= 0:
            in_comment = False
    return "\n".join(lines), origin
