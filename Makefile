# usvlab: the two commands of the README.
#   make demo   set up, then run the paper's scenarios with every policy (figures + table)
#   make test   set up, then lint, type-check, build the docs and run the whole test suite
# and, for the inner loop of development:
#   make test-fast   the tests without the closed-loop scenario runs (marker "slow"), no lint
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
OUT    ?= runs/paper

.PHONY: setup demo test test-fast lint docs docs-reference bench bench-large figures clean mutation world-study sensing-study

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

# The hypothesis profile "ci" is derandomised: the same examples on every run.  The test files are spread over
# TEST_WORKERS processes (pytest-xdist, a file's tests in one process: its module fixtures are built once).
TEST_WORKERS ?= 2
test: setup $(VENV)/.installed-example lint docs
	HYPOTHESIS_PROFILE=ci $(BIN)/python -m pytest -q -n $(TEST_WORKERS) --dist loadfile

test-fast: setup $(VENV)/.installed-example
	$(BIN)/python -m pytest -q -m "not slow"

bench: setup
	$(BIN)/usvlab bench

# The 1,000-scenario x 3-policy batch on every core (several minutes).
bench-large: setup
	$(BIN)/usvlab bench --large 1000

# The disturbance study of docs/world.md (about 20 minutes on two cores): the canonical suite, 200 random encounters
# and 100 channel encounters, in calm water and in a 0.5 and a 1.0 m/s current of random direction with a 10 m/s
# wind of random direction; then its tables (scenarios/disturbance/tables.py).  sbg_srf cannot keep clear of
# land, so the channel suite runs the other variants.
WORLD ?= out/world
WORLD_SET = --set components.guidance.params.switch_on_passing=true
WORLD_C05 = components.disturbances=[{kind: current, params: {speed: 0.5, direction: null}}, {kind: wind, params: {speed: 10, direction: null}}]
WORLD_C10 = components.disturbances=[{kind: current, params: {speed: 1.0, direction: null}}, {kind: wind, params: {speed: 10, direction: null}}]
world-study: setup
	$(BIN)/usvlab generate random_encounters --count 200 --seed 1 --out $(WORLD)/suites/random200 --overwrite
	$(BIN)/usvlab generate channel --count 100 --seed 1 --out $(WORLD)/suites/channel100 --overwrite
	for suite in canonical random200 channel100; do \
	  src=$(WORLD)/suites/$$suite; [ $$suite = canonical ] && src=scenarios/canonical; \
	  pol=scenarios/disturbance/policies.yaml; [ $$suite = channel100 ] && pol=scenarios/disturbance/policies_land.yaml; \
	  $(BIN)/usvlab batch $$src --out $(WORLD)/$$suite-calm --avoidance $$pol --overwrite $(WORLD_SET) && \
	  $(BIN)/usvlab batch $$src --out $(WORLD)/$$suite-c05 --avoidance $$pol --overwrite $(WORLD_SET) --set '$(WORLD_C05)' && \
	  $(BIN)/usvlab batch $$src --out $(WORLD)/$$suite-c10 --avoidance $$pol --overwrite $(WORLD_SET) --set '$(WORLD_C10)' || exit 1; \
	done
	$(BIN)/python scenarios/disturbance/tables.py $(WORLD) > $(WORLD)/tables.md
	@echo "tables: $(WORLD)/tables.md"

# The sensing study of docs/sensing.md (about 15 minutes on two cores): the canonical suite and 200 generated COLREG
# encounters (1-3 targets) with pvo, vo and sbg_srf, seeing the truth, radar + a Kalman tracker, and AIS at its
# reporting intervals with 5 % of the reports lost; then its tables (scenarios/sensing/tables.py).
SENSING ?= out/sensing
SENSING_SET = --set components.guidance.params.switch_on_passing=true --set engine.stop_at_goal=true
sensing-study: setup
	$(BIN)/usvlab generate colreg --count 200 --seed 1 --set 'targets=[1, 3]' --out $(SENSING)/suites/colreg200 --overwrite
	for suite in canonical colreg200; do \
	  src=$(SENSING)/suites/$$suite; [ $$suite = canonical ] && src=scenarios/canonical; \
	  $(BIN)/usvlab batch $$src --out $(SENSING)/$$suite-truth --overwrite $(SENSING_SET) && \
	  $(BIN)/usvlab batch $$src --out $(SENSING)/$$suite-radar --overwrite $(SENSING_SET) \
	    --set components.sensor.kind=radar --set components.tracker.kind=kalman && \
	  $(BIN)/usvlab batch $$src --out $(SENSING)/$$suite-ais --overwrite $(SENSING_SET) \
	    --set components.sensor.kind=ais || exit 1; \
	done
	$(BIN)/python scenarios/sensing/tables.py $(SENSING) > $(SENSING)/tables.md
	@echo "tables: $(SENSING)/tables.md"

# Refresh the documentation's figures from a fresh run of the paper's experiments.
figures: demo
	for s in head_on overtaking crossing multi_vessel crossing_enu multi_vessel_enu; do \
	  for f in trajectory distance_xte course_speed; do cp $(OUT)/$$s/$$f.png docs/figures/$${s}_$$f.png; done; \
	done

# Mutation testing (mutmut 3) of the CPA, velocity-obstacle, COLREG and kernel modules against their fast tests,
# then the surviving mutants; docs/mutation.md.  Not part of `make test` (about 5 minutes on two cores).
# mutmut wants the packages at the top of the folder it runs in and leaves decorated functions alone, so it
# runs in mutants/, a copy of usvlab, usvlab_avoidance and the tests in which the kernels' @numba.njit is
# applied after mutmut's trampolines: the original kernels and every mutant of them run compiled.
mutation: setup
	test -x $(BIN)/mutmut || $(BIN)/python -m pip install --quiet -e '.[mutation]'
	rm -rf mutants && mkdir mutants
	cp -r framework/usvlab plugins/usvlab_avoidance tests pyproject.toml mutants/
	cd mutants/usvlab_avoidance && \
	  names=$$(sed -n '/^@numba\.njit/{n;s/^def \([A-Za-z0-9_]*\).*/"\1", /p;}' kernels.py | tr -d '\n') && test -n "$$names" && \
	  sed -i 's/^@numba\.njit(.*)$$/# &: applied at the end of the module (make mutation)/' kernels.py && \
	  ! grep -q '^@' kernels.py && \
	  printf '%s\n' '' '# make mutation: the trampolines stay Python, what they dispatch to is compiled' \
	    "for _name in ($$names):" \
	    '    _mutants = globals().get(f"mutants_x_{_name}__mutmut")' \
	    '    for _key, _f in [(None, globals()[_name])] if _mutants is None else list(_mutants.items()):' \
	    '        (globals() if _key is None else _mutants)[_key or _name] = numba.njit(nogil=True)(_f)' >> kernels.py
	cd mutants && USVLAB_MUTATION=1 HYPOTHESIS_PROFILE=ci $(abspath $(BIN))/mutmut run --max-children 2
	cd mutants && $(abspath $(BIN))/mutmut results

clean:
	rm -rf $(VENV) runs site mutants .pytest_cache .hypothesis .mypy_cache .ruff_cache
