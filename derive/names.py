"""Rules for the strings of a model file that reach generated text (C, C++, Markdown).

A robot name becomes a C prefix (`<name>_step`, `<NAME>_N`), a header file name (`<name>.h`)
and a C++ namespace; joint and link names become comments and URDF names; the title goes into
comments and Markdown. Each is refused here, with the reason, unless it is harmless in all of
them: generated code is never escaped into safety after the fact.
"""

from __future__ import annotations

import re

IDENT = re.compile(r"^[a-z][a-z0-9_]{0,31}$")
# A title: one line of plain words. No '*' or '/' (comment delimiters), no '\' (line splices),
# no '#', no '?' (trigraphs like ??/), no control characters, ASCII only.
TITLE = re.compile(r"^[A-Za-z0-9 ,.:;()'+&_-]{1,100}$")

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


def robot_name_problem(name: str) -> str | None:
    """Why `name` cannot be a robot name, or None."""
    if not IDENT.match(name):
        return "must be a lowercase C identifier of at most 32 characters"
    if name in _KEYWORDS:
        return f"'{name}' is a C or C++ keyword"
    if name in _STANDARD:
        return (f"'{name}' collides with a standard header or identifier (its generated "
                f"{name}.h, {name}_* symbols or namespace {name} would shadow or clash)")
    return None


def title_problem(title: str) -> str | None:
    if not TITLE.match(title):
        return ("must be one line of at most 100 ASCII letters, digits, spaces and , . : ; ( ) "
                "' + & _ - (it is printed into C comments and Markdown)")
    return None


def file_label(name: str) -> str:
    """A model file's name as it may appear in a generated comment or Markdown."""
    return re.sub(r"[^A-Za-z0-9._+-]", "_", name)
