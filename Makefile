# torch_explore: `make demo` runs the main job, `make test` the lint and test suite.
# Each target sets up .venv itself from a fresh clone. The CPU build of PyTorch is installed
# first, since a plain `torch` requirement would pull a multi-GB CUDA build; override with e.g.
#   make test TORCH="torch==2.13.0"    or    make test PYTHON=python3.11

PYTHON ?= python3
VENV ?= .venv
TORCH ?= torch==2.13.0
OUT ?= runs/demo
BIN := $(VENV)/bin
# one stamp per TORCH value: `make test TORCH=...` reinstalls PyTorch into an existing .venv
STAMP := $(VENV)/.torch-explore-installed-$(shell printf '%s' '$(TORCH)' | cksum | cut -d' ' -f1)

.PHONY: demo test test-eager test-slow lint format bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet "$(TORCH)"
	$(BIN)/python -m pip install --quiet -e ".[dev]"
	rm -f $(VENV)/.torch-explore-installed*
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/torch-explore run --map maze --strategy gp --samples 10 --seed 0 --out $(OUT)

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

# the tests of everything the fused kernels compute, again with the fused path switched off:
# the eager torch reference stays green (and bit-identical where its tests say so)
EAGER_TESTS := tests/test_information.py tests/test_fov.py tests/test_heading_exploration.py \
	tests/test_actions.py tests/test_planner_identity.py tests/test_simulation.py \
	tests/test_planner.py tests/test_properties.py tests/test_raycaster.py

test: lint
	$(BIN)/python -m pytest
	TORCH_EXPLORE_FUSED=0 $(BIN)/python -m pytest -q $(EAGER_TESTS)

test-eager: $(STAMP)
	TORCH_EXPLORE_FUSED=0 $(BIN)/python -m pytest

test-slow: $(STAMP)
	$(BIN)/python -m pytest -m slow

format: $(STAMP)
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

bench: $(STAMP)
	$(BIN)/python benchmarks/run.py

clean:
	rm -rf $(VENV) runs .pytest_cache .ruff_cache
