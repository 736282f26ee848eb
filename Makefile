# The two commands of the quick start. Both set up the machine first (./setup.sh, idempotent).
.PHONY: run test test-quick lint setup

setup:
	./setup.sh

run: setup
	.venv/bin/smcgen run models/ets_marse.toml

test: setup
	.venv/bin/ruff check .
	.venv/bin/pytest --durations=25

# The inner loop: everything but the modules marked slow (toolchain builds, fuzzers, QEMU,
# clusters, the wheel, the determinism matrix). Not a substitute for `make test`.
test-quick: setup
	.venv/bin/ruff check .
	.venv/bin/pytest -m "not slow"

lint: setup
	.venv/bin/ruff check .
