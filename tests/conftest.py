"""pytest options and fixtures."""

from __future__ import annotations

import pytest

from .support import MODELS


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--update-golden", action="store_true",
                     help="regenerate generated/<robot>/ instead of failing on a stale file")


@pytest.fixture(params=[p.stem for p in MODELS])
def robot(request: pytest.FixtureRequest) -> str:
    return request.param
