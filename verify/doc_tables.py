"""Tables of the documentation rendered from a command's JSON, so that no page can quote a figure
the command did not print.

A page holds a block

    <!-- table datasheet ets_marse -->

    | ... the rendered table ... |

    <!-- /table -->

whose inside is the table of that kind rendered from docs/data/<kind>-<robot>.json, the file
`smcgen datasheet <robot> --json` writes. The site renders every block at build time (this
module is also mkdocs' hook: mkdocs.yml, `hooks`); README.md, which GitHub shows as written,
keeps its rendering in the file, and tests/test_doc_tables.py fails with a diff when a block
differs from its JSON (`pytest tests/test_doc_tables.py --update-golden` rewrites them).
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from pathlib import Path

from smcgen.verify.datasheet import Datasheet, instruction_table, table

DATA = Path(__file__).resolve().parent.parent / "docs" / "data"

BLOCK = re.compile(r"(<!-- table (?P<kind>[\w-]+) (?P<robot>\w+) -->\n)(?P<body>.*?)"
                   r"(<!-- /table -->)", re.S)

# Each kind: the JSON file's stem and how its table is rendered.
KINDS: dict[str, tuple[str, Callable[[Datasheet], str]]] = {
    "datasheet": ("datasheet", table),
    "datasheet-instructions": ("datasheet", instruction_table),
}


def data_file(kind: str, robot: str) -> Path:
    return DATA / f"{KINDS[kind][0]}-{robot}.json"


def render(kind: str, robot: str) -> str:
    """The table of `kind` for `robot` from its JSON, as markdown lines ending in a newline."""
    if kind not in KINDS:
        raise KeyError(f"table kind {kind!r}: not one of {', '.join(KINDS)}")
    sheet = Datasheet.from_json(json.loads(data_file(kind, robot).read_text()))
    return KINDS[kind][1](sheet)


def expand(text: str) -> str:
    """`text` with the inside of every table block rendered afresh."""
    # blank lines about the table, so no Markdown reads a marker as one of its rows
    return BLOCK.sub(lambda m: m.group(1) + "\n" + render(m["kind"], m["robot"]) + "\n"
                     + m.group(5), text)


def blocks(text: str) -> list[tuple[str, str, str]]:
    """(kind, robot, inside) of every table block of `text`."""
    return [(m["kind"], m["robot"], m["body"]) for m in BLOCK.finditer(text)]


def on_page_markdown(markdown: str, **_: object) -> str:
    """mkdocs' hook: every page's blocks rendered from the JSON at build time."""
    return expand(markdown)
