# Two commands: `make run` (the benchmark on a generated 2x2 grid: does the city learner beat
# five tuned baselines there?) and `make test`. The paper's study: marl-tsc replicate.
# Both create .venv when missing and install the project into it (`make run` without the
# test-only extras, so that it starts sooner on a fresh machine).
PYTHON ?= python3
VENV ?= .venv
TORCH_SPEC ?= torch==2.13.0
BIN := $(VENV)/bin

.PHONY: setup run test lint format clean

setup: $(VENV)/.installed

# the library and its command lines: what `make run` needs
$(VENV)/.core: pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet "$(TORCH_SPEC)"
	$(BIN)/python -m pip install --quiet -e . "$(TORCH_SPEC)"
	touch $@

# every extra, for the tests: TORCH_SPEC again, so that no extra (BenchMARL pulls torchvision)
# upgrades torch to a CUDA build
$(VENV)/.installed: $(VENV)/.core
	$(BIN)/python -m pip install --quiet -e ".[test,dev,ray,rllib,sb3,benchmarl]" "$(TORCH_SPEC)"
	touch $@

run: $(VENV)/.core
	$(BIN)/marl-tsc benchmark --net grid2x2 --seeds 0 1 2 --out results/first

test: setup
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/lint-imports
	$(BIN)/python -m pytest -q -n auto --dist loadgroup

format: setup
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

clean:
	rm -rf $(VENV) results .pytest_cache .ruff_cache
