# usvlab: the two commands of the README.
#   make demo   set up, then run the paper's scenarios with every policy (figures + table)
#   make test   set up, then run the test suite
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
OUT    ?= runs/paper

.PHONY: setup demo test bench figures clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(VENV)/.installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $@

# The example third-party plugin is installed for the tests, which discover
# it through its entry point exactly as a user's own package would be.
$(VENV)/.installed-example: plugins/usvlab-ilos/pyproject.toml $(VENV)/.installed
	$(BIN)/python -m pip install --quiet -e plugins/usvlab-ilos
	touch $@

setup: $(VENV)/.installed

demo: setup
	$(BIN)/usvlab paper --out $(OUT)

test: setup $(VENV)/.installed-example
	$(BIN)/python -m pytest -q

bench: setup
	$(BIN)/usvlab bench

# Refresh the README's figures from a fresh run of the paper's experiments.
figures: demo
	for s in head_on overtaking crossing multi_vessel crossing_enu multi_vessel_enu; do \
	  for f in trajectory distance_xte course_speed; do cp $(OUT)/$$s/$$f.png docs/figures/$${s}_$$f.png; done; \
	done

clean:
	rm -rf $(VENV) runs .pytest_cache .hypothesis
