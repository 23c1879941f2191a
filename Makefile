# Two commands on a fresh machine: `make train` and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
# Pinned for installing here: any other torch request pulls a CUDA build of several GB.
TORCH := torch==2.13.0
ARGS ?=

.PHONY: install install-ray train test lint mutants mutation clean

$(BIN)/lunar-dqn: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --upgrade pip
	$(BIN)/pip install "$(TORCH)"
	$(BIN)/pip install -e ".[dev]"
	@touch $@

install: $(BIN)/lunar-dqn

# the Ray backend (the ray extra, about 600 MB): CI and the mutants install it, `make train` never does
$(VENV)/.ray: $(BIN)/lunar-dqn
	$(BIN)/pip install -e ".[ray]"
	@touch $@

install-ray: $(VENV)/.ray

train: install
	$(BIN)/lunar-dqn train --preset default $(ARGS)

# one pytest worker per core (at most 4), a test file's tests on one worker (they share fixtures)
test: install
	$(BIN)/python -m pytest -n auto --maxprocesses 4 --dist loadfile

lint: install
	$(BIN)/ruff check src tests benchmarks tools

# named mutations of the core against the tests that should catch them; lists survivors (not CI)
mutants: install install-ray
	$(BIN)/python tools/mutants.py $(ARGS)

# a mutation score per module (mutmut, the dev extra), each against its own tests: make mutation MODULE="rng stats" (not CI)
MODULE ?=
mutation: install
	$(BIN)/python tools/mutation.py $(MODULE)

clean:
	rm -rf $(VENV) build src/*.egg-info
