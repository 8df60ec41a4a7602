# Two commands (README): `make demo` runs the main job, `make test` runs the tests.
# Each creates .venv with Python 3.11 and installs the pinned requirements first.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
REQ    := requirements/ros.txt requirements/runtime.txt requirements/test.txt requirements/bench.txt
STAMP  := $(VENV)/.installed

.PHONY: venv demo test bench bench-tsid clean

venv: $(STAMP)

$(STAMP): $(REQ) requirements/constraints.txt setup.py setup.cfg package.xml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet $(addprefix -r ,$(REQ)) -c requirements/constraints.txt
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e .
	touch $@

# `make demo`: the main job over ROS in lockstep, every row (E1, E2 Table I, the floor, the
# alternatives), one bag per run -> results/table.md, results/metrics.json, results/*.png.
# DEMO_ARGS passes options through, e.g. `make demo DEMO_ARGS="--quick --jobs 2"`.
DEMO_ARGS ?=
demo: $(STAMP)
	$(PY) -m smooth_constraint_control.study.experiments $(DEMO_ARGS)

test: $(STAMP)
	$(PY) -m pytest test -ra

# `make bench`: every benchmark in one run (benchmarks/bench.py) -> results/bench.json, the table
# printed and written into docs/bench.md. The benchmark-only requirements (requirements/bench.txt,
# never runtime ones) are installed into the venv first. The TSID peers run in a separate venv,
# built once by `make bench-tsid` (a source build, 10-25 min); without it they are reported as
# not run, with the reason.
BENCH_STAMP := $(VENV)/.bench-installed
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
