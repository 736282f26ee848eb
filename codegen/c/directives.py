"""Where a piece of C holds a preprocessor directive, found as the C translator finds one.

A law's step.c is pasted into the controller's source ahead of the shared step, so a macro it
defines (`#define fmin(a, b) (a)`), undefines (`#undef R`) or a pragma it sets (`#pragma GCC
optimize ("fast-math")`) reaches the shared step and every law after it, and an `#include`
brings in what the header promises the firmware does without. A directive is not only a line
that starts with `#`: translation phases 1 to 3 (C11 5.1.1.2) make `??=define` (a trigraph,
which gcc's -std=c99 honours), `%:define` (a digraph), `/* note */ # define` and a `#` spliced
onto the next line by a backslash directives too, while a `#` in a comment or a string is not
one. This reads the text through those phases.
"""

from __future__ import annotations

_TRIGRAPHS = {"=": "#", "(": "[", "/": "\\", ")": "]", "'": "^", "<": "{", "!": "|",
              ">": "}", "-": "~"}


def _phases_1_2(text: str) -> list[tuple[str, int]]:
    """The characters after trigraph replacement and line splicing, each with the 1-based line
    of the source it came from."""
    chars: list[tuple[str, int]] = []
    line, k = 1, 0
    while k < len(text):
        c = text[k]
        if c == "?" and text.startswith("??", k) and k + 2 < len(text) \
                and text[k + 2] in _TRIGRAPHS:
            chars.append((_TRIGRAPHS[text[k + 2]], line))
            k += 3
            continue
        chars.append((c, line))
        if c == "\n":
            line += 1
        k += 1
    out: list[tuple[str, int]] = []
    k = 0
    while k < len(chars):
        if chars[k][0] == "\\" and k + 1 < len(chars) and chars[k + 1][0] == "\n":
            k += 2  # a splice: the next line continues this one
            continue
        out.append(chars[k])
        k += 1
    return out


def directive_lines(text: str) -> list[int]:
    """The 1-based lines of `text` where a preprocessing directive begins."""
    chars = _phases_1_2(text)
    found: list[int] = []
    at_line_start = True  # only white space (and comments) so far on this logical line
    k, n = 0, len(chars)
    while k < n:
        c, line = chars[k]
        nxt = chars[k + 1][0] if k + 1 < n else ""
        if c == "/" and nxt == "*":  # a comment is one space
            end = k + 2
            while end + 1 < n and not (chars[end][0] == "*" and chars[end + 1][0] == "/"):
                end += 1
            k = end + 2
            continue
        if c == "/" and nxt == "/":
            while k < n and chars[k][0] != "\n":
                k += 1
            continue
        if c == "\n":
            at_line_start = True
        elif c in " \t\v\f\r":
            pass
        elif at_line_start and (c == "#" or (c == "%" and nxt == ":")):
            found.append(line)
            at_line_start = False
        elif c in "\"'":  # a string or character literal, escapes included
            k += 1
            while k < n and chars[k][0] not in (c, "\n"):
                k += 2 if chars[k][0] == "\\" else 1
            at_line_start = False
        else:
            at_line_start = False
        k += 1
    return found
