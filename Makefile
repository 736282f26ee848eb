# The two commands of the quick start. Both set up the machine first (./setup.sh, idempotent).
.PHONY: run test lint setup

setup:
	./setup.sh

run: setup
	.venv/bin/smcgen run models/ets_marse.toml

test: setup
	.venv/bin/ruff check .
	.venv/bin/pytest

lint: setup
	.venv/bin/ruff check .
