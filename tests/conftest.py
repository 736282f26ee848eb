"""pytest options and fixtures."""

from __future__ import annotations

import pytest

from .support import FIGURES, MODELS


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--update-golden", action="store_true",
                     help="regenerate generated/<robot>/ instead of failing on a stale file")
    parser.addoption("--bench", action="store_true",
                     help="also build bench's harness (minutes of Pinocchio's templates) and "
                          "check its peers and counts on the PUMA 560 (tests/test_bench.py)")
    parser.addoption("--all-targets", action="store_true",
                     help="also run the adversarial worst case on rv32imafc (float), which "
                          "the Cortex-M4F's float build and rv64gc's RISC-V build cover "
                          "in the default suite (tests/test_targets.py)")
    parser.addoption("--all-arms", action="store_true",
                     help="also run the identification of the arms known to fall short "
                          "(tests/test_identify_arms.py's SHORT, strict expected failures)")


@pytest.fixture(params=[p.stem for p in MODELS])
def robot(request: pytest.FixtureRequest) -> str:
    return request.param


def pytest_sessionfinish(session: pytest.Session) -> None:
    """Under pytest-xdist, a worker hands its figures to the controller (`workeroutput`)."""
    out = getattr(session.config, "workeroutput", None)
    if out is not None:
        out["smcgen_figures"] = list(FIGURES)


@pytest.hookimpl(optionalhook=True)
def pytest_testnodedown(node, error) -> None:
    FIGURES.extend(getattr(node, "workeroutput", {}).get("smcgen_figures", []))


def pytest_terminal_summary(terminalreporter: pytest.TerminalReporter) -> None:
    """Figures the tests measured (sizes, achieved errors): printed, never asserted as timings."""
    if FIGURES:
        terminalreporter.section("smcgen figures")
        for line in FIGURES:
            terminalreporter.write_line(line)
