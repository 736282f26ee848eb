# The two commands of the quick start. Both set up the machine first (./setup.sh, idempotent).
.PHONY: run test test-quick lint docs setup

setup:
	./setup.sh

run: setup
	.venv/bin/smcgen run models/ets_marse.toml

test: setup
	.venv/bin/ruff check .
	NO_MKDOCS_2_WARNING=1 .venv/bin/mkdocs build --strict --quiet
	.venv/bin/pytest -m "not slow" -n 2 --durations=10
	.venv/bin/pytest -m slow -n 2 --dist loadfile --durations=25

# The inner loop: everything but the tests marked slow (toolchain builds, fuzzers, QEMU,
# clusters, the wheel, the determinism matrix), on both cores. Not a substitute for `make test`,
# whose second phase runs the slow ones on both cores too, a file per worker (a module's
# fixtures, Eva's and cppcheck's among them, are then built once), each under the other's load.
test-quick: setup
	.venv/bin/ruff check .
	.venv/bin/pytest -m "not slow" -n 2

lint: setup
	.venv/bin/ruff check .

docs: setup  # the site in build/site; `.venv/bin/mkdocs serve` to browse it
	NO_MKDOCS_2_WARNING=1 .venv/bin/mkdocs build --strict
