"""Rules for the strings of a model file that reach generated text (C, C++, Markdown).

A robot name becomes a C prefix (`<name>_step`, `<NAME>_N`), a header file name (`<name>.h`)
and a C++ namespace; joint and link names become comments and URDF names; the title goes into
comments and Markdown. Each is refused here, with the reason, unless it is harmless in all of
them: generated code is never escaped into safety after the fact.
"""

from __future__ import annotations

import re

# Matched with `fullmatch` only: `$` also matches before a trailing newline, so `match` with
# `^...$` would let "ets_marse\n" through into file names and C.
IDENT = re.compile(r"[a-z][a-z0-9_]{0,31}")
# A title: one line of plain words. No '*' or '/' (comment delimiters), no '\' (line splices),
# no '#', no '?' (trigraphs like ??/), no control characters, ASCII only.
TITLE = re.compile(r"[A-Za-z0-9 ,.:;()'+&_-]{1,100}")

# C99/C11 and C++17 keywords.
_KEYWORDS = frozenset((
    "auto", "break", "case", "char", "const", "continue", "default", "do", "double", "else",
    "enum", "extern", "float", "for", "goto", "if", "inline", "int", "long", "register",
    "restrict", "return", "short", "signed", "sizeof", "static", "struct", "switch", "typedef",
    "union", "unsigned", "void", "volatile", "while", "alignas", "alignof", "and", "and_eq",
    "asm", "bitand", "bitor", "bool", "catch", "char16_t", "char32_t", "class", "compl",
    "constexpr", "const_cast", "decltype", "delete", "dynamic_cast", "explicit", "export",
    "false", "friend", "mutable", "namespace", "new", "noexcept", "not", "not_eq", "nullptr",
    "operator", "or", "or_eq", "private", "protected", "public", "reinterpret_cast",
    "static_assert", "static_cast", "template", "this", "thread_local", "throw", "true", "try",
    "typeid", "typename", "using", "virtual", "wchar_t", "xor", "xor_eq",
))
# Standard headers a `<name>.h` would shadow, and identifiers of the C/C++ standard libraries
# and the runtime that a prefix or namespace of that name collides with.
_STANDARD = frozenset((
    "assert", "complex", "ctype", "errno", "fenv", "float", "inttypes", "iso646", "limits",
    "locale", "math", "setjmp", "signal", "stdalign", "stdarg", "stdatomic", "stdbool",
    "stddef", "stdint", "stdio", "stdlib", "stdnoreturn", "string", "tgmath", "threads",
    "time", "uchar", "wchar", "wctype", "main", "std", "eigen", "smc", "abs", "acos", "asin",
    "atan", "atan2", "ceil", "cos", "cosh", "exp", "fabs", "floor", "fmod", "frexp", "ldexp",
    "log", "log10", "modf", "pow", "sin", "sinh", "sqrt", "tan", "tanh", "copysign", "hypot",
    "fmin", "fmax", "round", "trunc", "cbrt", "erf", "exp2", "expm1", "log1p", "log2", "nan",
    "printf", "malloc", "free", "calloc", "realloc", "exit", "abort", "memcpy", "memset",
))


def is_identifier(name: object) -> bool:
    """A lowercase C identifier of at most 32 characters, the whole string."""
    return isinstance(name, str) and IDENT.fullmatch(name) is not None


def robot_name_problem(name: str) -> str | None:
    """Why `name` cannot be a robot name, or None."""
    if not is_identifier(name):
        return "must be a lowercase C identifier of at most 32 characters"
    if name in _KEYWORDS:
        return f"'{name}' is a C or C++ keyword"
    if name in _STANDARD:
        return (f"'{name}' collides with a standard header or identifier (its generated "
                f"{name}.h, {name}_* symbols or namespace {name} would shadow or clash)")
    return None


def title_problem(title: str) -> str | None:
    if not isinstance(title, str) or TITLE.fullmatch(title) is None:
        return ("must be one line of at most 100 ASCII letters, digits, spaces and , . : ; ( ) "
                "' + & _ - (it is printed into C comments and Markdown)")
    return None


def file_label(name: str) -> str:
    """An outside file's name as it may appear in a generated comment, Markdown or a TOML
    comment: every character but ASCII letters, digits and . _ + - becomes '_' (a newline in a
    file name must not end the comment and start a table)."""
    return re.sub(r"[^A-Za-z0-9._+-]", "_", name)


def comment_text(text: str) -> str:
    """Outside text (a URDF's link names) as it may stand in a one-line comment: anything but
    printable ASCII becomes '_', so no newline ends the comment."""
    return re.sub(r"[^\x20-\x7e]", "_", text)


def toml_string(text: str) -> str:
    """`text` as a TOML basic string, ASCII only: control characters and everything outside
    ASCII escaped (a character beyond the BMP as one \\UXXXXXXXX, which TOML requires; JSON's
    surrogate pairs are invalid TOML)."""
    out = []
    for ch in text:
        code = ord(ch)
        if ch in '"\\':
            out.append("\\" + ch)
        elif 0x20 <= code < 0x7F:
            out.append(ch)
        elif 0xD800 <= code <= 0xDFFF:  # a lone surrogate (undecodable bytes): not a character
            out.append("\\uFFFD")
        elif code <= 0xFFFF:
            out.append(f"\\u{code:04X}")
        else:
            out.append(f"\\U{code:08X}")
    return '"' + "".join(out) + '"'
