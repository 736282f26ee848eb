"""The documentation's tables are renderings of a command's JSON (verify/doc_tables.py): README
holds them as rendered, the site renders them at build time, and neither can say a figure the
JSON does not hold."""

from __future__ import annotations

import difflib
import json

import pytest
from smcgen.verify import doc_tables
from smcgen.verify.datasheet import INSTRUCTION_ROWS

from .support import ROOT

PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def test_every_table_block_is_its_json_rendered(request: pytest.FixtureRequest) -> None:
    """Each block of README and the pages is what its JSON renders to; `--update-golden`
    rewrites the blocks (after `smcgen datasheet ROBOT --json docs/data/datasheet-ROBOT.json`)."""
    found = 0
    for page in PAGES:
        text = page.read_text()
        fresh = doc_tables.expand(text)
        found += len(doc_tables.blocks(text))
        if fresh == text:
            continue
        if request.config.getoption("--update-golden"):
            page.write_text(fresh)
            continue
        diff = "".join(difflib.unified_diff(text.splitlines(True), fresh.splitlines(True),
                                            str(page.relative_to(ROOT)), "rendered"))
        pytest.fail(f"{page.name}: a table differs from its JSON; rerun with "
                    f"'pytest tests/test_doc_tables.py --update-golden'\n{diff}")
    assert found >= 2  # README's datasheet and docs/firmware.md's instruction counts


def test_the_pages_quote_the_datasheet_where_they_show_it() -> None:
    """README's datasheet and firmware.md's instruction counts are blocks, not pasted tables."""
    readme = doc_tables.blocks((ROOT / "README.md").read_text())
    firmware = doc_tables.blocks((ROOT / "docs" / "firmware.md").read_text())
    assert ("datasheet", "ets_marse") in [(k, r) for k, r, _ in readme]
    assert ("datasheet-instructions", "ets_marse") in [(k, r) for k, r, _ in firmware]
    sheet = json.loads(doc_tables.data_file("datasheet", "ets_marse").read_text())
    assert {t["target"] for t in sheet["targets"]} == {"cortex-m7", "cortex-m4f", "rv32imafc",
                                                      "rv64gc"}
    # every instruction row measured, so the tables show them all
    assert all(set(INSTRUCTION_ROWS) <= set(t["instructions"]) for t in sheet["targets"])


def test_a_stale_block_is_rendered_afresh_and_named_when_unknown() -> None:
    """The hook replaces whatever a block holds; a kind nobody renders is an error naming it."""
    stale = "before\n<!-- table datasheet-instructions ets_marse -->\n| old | 1 |\n<!-- /table -->\n"
    out = doc_tables.on_page_markdown(stale)
    assert "| old | 1 |" not in out and out.startswith("before\n")
    assert doc_tables.render("datasheet-instructions", "ets_marse") in out
    with pytest.raises(KeyError, match="table kind 'nonsense'"):
        doc_tables.expand("<!-- table nonsense ets_marse -->\n<!-- /table -->")
