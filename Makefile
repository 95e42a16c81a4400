# The two commands a new user runs: `make demo` and `make test`.
# Each creates .venv if it is missing and installs the project into it.

PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
DEMO_OUT ?= demo-out

.PHONY: demo test lint bench paper clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test,plot]'
	touch $(STAMP)

# The main job on the shipped default scenario: check it, plan and export it, then fly the
# export on simulated MAVLink vehicles over UDP loopback and compare the flight with the plan.
demo: $(STAMP)
	$(BIN)/gcsplan scenario check
	$(BIN)/gcsplan export --out $(DEMO_OUT) --force
	$(BIN)/gcsplan simulate $(DEMO_OUT) --speedup 20

test: $(STAMP)
	$(BIN)/python -m pytest -q tests sitl_tests

lint: $(STAMP)
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	$(BIN)/ruff check gcsplan mission_export tests sitl_tests bench
	$(BIN)/mypy gcsplan mission_export

# Speed and memory benchmarks: each prints its tables (none of them pass or fail).
BENCHES := load routing trajectory export link stream autopilot gnss

bench: $(STAMP)
	$(BIN)/python -m pip install --quiet -e '.[bench]'
	for b in $(BENCHES); do echo "== bench/$$b.py"; $(BIN)/python bench/$$b.py || exit 1; done

# The paper's experiments (Section 7) on our implementation: bench/results/*.md and PNGs.
paper: $(STAMP)
	$(BIN)/python -m pip install --quiet -e '.[bench]'
	$(BIN)/python bench/paper.py

clean:
	rm -rf $(VENV) $(DEMO_OUT) build *.egg-info
