# Two commands (README): `make demo` runs the main job, `make test` runs the tests.
# Each creates .venv with Python 3.11 and installs the pinned requirements first (`make venv`:
# ros, runtime and test requirements; the benchmark-only ones, requirements/bench.txt, come with
# `make bench` and `make test`, whose benchmark smoke tests run the qpsolvers peers).
# PYTHON: the interpreter the venv is made from; it must be Python 3.11 (checked).
PYTHON ?= $(shell command -v python3.11 2>/dev/null || echo python3)
VENV   ?= .venv
PY     := $(VENV)/bin/python
REQ    := requirements/ros.txt requirements/runtime.txt requirements/test.txt
STAMP  := $(VENV)/.installed
BENCH_STAMP := $(VENV)/.bench-installed

.PHONY: venv demo sweep study test bench bench-tsid clean check-python

venv: $(STAMP)

check-python:
	@$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info[:2] == (3, 11) else 1)' 2>/dev/null || { \
	  echo "error: $(PYTHON) is not Python 3.11 (found: $$($(PYTHON) --version 2>&1)); the pinned" \
	       "requirements are for 3.11: make PYTHON=/path/to/python3.11 ..." >&2; exit 1; }

$(STAMP): $(REQ) requirements/constraints.txt setup.py setup.cfg package.xml \
		whole_body_controller/native/model_update.cpp
	@$(MAKE) --no-print-directory check-python PYTHON="$(PYTHON)"
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet $(addprefix -r ,$(REQ)) -c requirements/constraints.txt
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e .
	touch $@

# `make demo`: the main job over ROS in lockstep, every row (E1, E2 Table I, the floor, the
# alternatives), one bag per run -> results/table.md, results/metrics.json, results/*.png
# (two runs at once, each one's nodes composed in one process: one core per run). DEMO_ARGS adds
# options, e.g. `make demo DEMO_ARGS=--quick` (the same layout, shorter runs, into results/quick)
# or DEMO_ARGS="--jobs 1 --no-composed" (one run at a time, four processes each).
DEMO_ARGS ?=
demo: $(STAMP)
	$(PY) -m smooth_constraint_control.study.experiments $(DEMO_ARGS)

# `make sweep`: the alpha/beta x N_T map of the obstacle MPC on Table I's E2, in process (the same
# loop as over ROS) -> results/sweep.json, results/fig_sweep.png. SWEEP_ARGS: e.g. "--jobs 1",
# "--resume" (keep the points already made by the same code).
SWEEP_ARGS ?=
sweep: $(STAMP)
	$(PY) -m smooth_constraint_control.study.sweep $(SWEEP_ARGS)

# `make study`: Table I over random scenes (seeded; the LWR and the Panda), each scene a task of a
# Dask local cluster of two worker processes -> results/study.json, results/fig_study.png (the
# finished scenes are kept in results/study/: a rerun does only the others). STUDY_ARGS: e.g.
# "--scenes 1000", "--address tcp://host:8786" (an existing cluster), "--fresh".
STUDY_ARGS ?=
study: $(STAMP)
	$(PY) -m smooth_constraint_control.study.montecarlo $(STUDY_ARGS)

test: $(BENCH_STAMP)
	$(PY) -m pytest test -ra

# `make bench`: every benchmark in one run (benchmarks/bench.py) -> results/bench.json, the table
# printed and written into docs/bench.md. The benchmark-only requirements (requirements/bench.txt,
# never runtime ones) are installed into the venv first. The TSID peers run in a separate venv,
# built once by `make bench-tsid` (a source build, 10-25 min); without it they are reported as
# not run, with the reason.
TSID_VENV   ?= benchmarks/.venv-tsid

$(BENCH_STAMP): $(STAMP) requirements/bench.txt
	$(PY) -m pip install --quiet -r requirements/bench.txt -c requirements/constraints.txt
	touch $@

bench: $(BENCH_STAMP)
	$(PY) benchmarks/bench.py --profile --tsid-python $(TSID_VENV)/bin/python

bench-tsid: $(TSID_VENV)/.installed

$(TSID_VENV)/.installed: requirements/bench-tsid.txt benchmarks/make_tsid_venv.sh
	bash benchmarks/make_tsid_venv.sh $(TSID_VENV)
	touch $@

clean:
	rm -rf $(VENV) build install log *.egg-info
