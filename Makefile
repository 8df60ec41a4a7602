# Two commands (README): `make demo` runs the main job, `make test` runs the tests.
# Each creates .venv with Python 3.11 and installs the pinned requirements first.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
REQ    := requirements/ros.txt requirements/runtime.txt requirements/test.txt
STAMP  := $(VENV)/.installed

.PHONY: venv demo test bench clean

venv: $(STAMP)

$(STAMP): $(REQ) requirements/constraints.txt setup.py setup.cfg package.xml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet $(addprefix -r ,$(REQ)) -c requirements/constraints.txt
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e .
	touch $@

demo: $(STAMP)
	$(PY) -m smooth_constraint_control.demo

test: $(STAMP)
	$(PY) -m pytest test -ra

bench: $(STAMP)
	@ls benchmarks/*.py >/dev/null 2>&1 && for b in benchmarks/*.py; do $(PY) $$b || exit 1; done

clean:
	rm -rf $(VENV) build install log *.egg-info
