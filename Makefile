# Two entry points for people: `make demo` (the main job) and `make test` (what CI runs).
# Both create .venv with Python 3.11 when it is missing and install the project into it.
# `make containers` builds the image and flies the demo between two containers (podman; it needs
# no .venv); `make containers-test` is its test, kept out of `make test` (CI's time budget).
PYTHON ?= python3.11
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: demo test bench clean containers containers-test

# constraints.txt: the dependency versions CI was last verified with (pyproject.toml's ranges
# say what works; the pins make a fresh clone install what was tested).
$(STAMP): pyproject.toml constraints.txt
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -c constraints.txt -e '.[dev,plot,fast]'
	@touch $(STAMP)

demo: $(STAMP)
	$(BIN)/ferry-gcs demo

# The numba tour kernel is compiled (or loaded from its cache) once up front: tests that spawn
# worker processes would otherwise each compile it at the same time (~6 s each, cold).
test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/python -m mypy
	$(BIN)/python -m sitl_sim.core.compiled
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_fly.py

containers:
	docker/run-containers.sh

containers-test: $(STAMP)
	$(BIN)/python -m pytest -q -m containers tests/containers

clean:
	rm -rf $(VENV) build *.egg-info
