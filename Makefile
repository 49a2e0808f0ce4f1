# usvlab: the two commands of the README.
#   make demo   set up, then run the paper's scenarios with every policy (figures + table)
#   make test   set up, then lint, type-check, build the docs and run the whole test suite
# and, for the inner loop of development:
#   make test-fast   the tests without the closed-loop scenario runs (marker "slow"), no lint
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
OUT    ?= runs/paper

.PHONY: setup demo test test-fast lint docs docs-reference bench bench-large figures clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(VENV)/.installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[test,docs,dask]'
	touch $@

# The example third-party plugin is installed for the tests, which discover
# it through its entry point exactly as a user's own package would be.
$(VENV)/.installed-example: plugins/usvlab-ilos/pyproject.toml $(VENV)/.installed
	$(BIN)/python -m pip install --quiet -e plugins/usvlab-ilos
	touch $@

setup: $(VENV)/.installed

demo: setup
	$(BIN)/usvlab paper --out $(OUT)

lint: setup
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy
	$(BIN)/lint-imports --no-cache

docs: setup
	$(BIN)/mkdocs build --strict --quiet --site-dir site

# Regenerate the reference sections committed in docs/ (schema, components, CLI, API, example
# files) from the code; tests/test_docs.py fails while they are stale.
docs-reference: setup
	$(BIN)/python -m usvlab.app.docgen

# The hypothesis profile "ci" is derandomised: the same examples on every run.
test: setup $(VENV)/.installed-example lint docs
	HYPOTHESIS_PROFILE=ci $(BIN)/python -m pytest -q

test-fast: setup $(VENV)/.installed-example
	$(BIN)/python -m pytest -q -m "not slow"

bench: setup
	$(BIN)/usvlab bench

# The 1,000-scenario x 3-policy batch on every core (several minutes).
bench-large: setup
	$(BIN)/usvlab bench --large 1000

# Refresh the documentation's figures from a fresh run of the paper's experiments.
figures: demo
	for s in head_on overtaking crossing multi_vessel crossing_enu multi_vessel_enu; do \
	  for f in trajectory distance_xte course_speed; do cp $(OUT)/$$s/$$f.png docs/figures/$${s}_$$f.png; done; \
	done

clean:
	rm -rf $(VENV) runs site .pytest_cache .hypothesis .mypy_cache .ruff_cache
