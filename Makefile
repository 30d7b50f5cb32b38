# Everything runs from a local virtual environment built from nothing but python3 and pip.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp
OUT ?= out/paper

.PHONY: demo test test-fast bench mutation mutation-report clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[test,validate]"
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/turboelectric paper --out $(OUT) --force  # replaces only a previous report of its own

test: $(STAMP)
	$(BIN)/python -m pytest -q -n 2 --dist loadfile

test-fast: $(STAMP)
	$(BIN)/python -m pytest -q -m "not slow"

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_steady.py
	$(BIN)/python benchmarks/bench_transient.py
	$(BIN)/python benchmarks/bench_gain_design.py
	$(BIN)/python benchmarks/bench_closed_loop.py
	$(BIN)/python benchmarks/bench_step_cost.py
	$(BIN)/python benchmarks/bench_studies.py
	$(BIN)/python benchmarks/bench_electrical.py
	$(BIN)/python benchmarks/bench_paper.py
	$(BIN)/python benchmarks/bench_validation.py
	$(BIN)/python benchmarks/bench_performance.py
	$(BIN)/python benchmarks/bench_compile.py

# Not in CI: it runs for as long as its budget (tools/mutation.py; README, Development).
MUTATION_ARGS ?= --per-folder 200 --budget-min 60 --workers 2
mutation: $(STAMP)
	$(BIN)/python tools/mutation.py run $(MUTATION_ARGS)

mutation-report: $(STAMP)
	$(BIN)/python tools/mutation.py report

clean:
	rm -rf $(VENV) out .pytest_cache
