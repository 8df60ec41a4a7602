#!/usr/bin/env bash
# Build the TSID benchmark venv (docs/bench.md): a Python 3.11 venv with pin 4.1.0 and libtsid
# 1.10.0 compiled from its sdist with the Python interface on (one consistent build: the
# published tsid wheel crashes with a libtsid built here). About 10-25 min on 2 shared cores.
#   bash benchmarks/make_tsid_venv.sh [VENV]        (default benchmarks/.venv-tsid)
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${1:-benchmarks/.venv-tsid}
PYTHON=${PYTHON:-python3.11}
[ -x "$VENV/bin/python" ] || "$PYTHON" -m venv "$VENV"
"$VENV/bin/python" -m pip install --quiet --upgrade pip
"$VENV/bin/python" -m pip install --quiet -r requirements/bench-tsid.txt
CMEEL_RUN_TESTS=OFF CMEEL_JOBS=${CMEEL_JOBS:-2} CMEEL_CMAKE_ARGS="-DBUILD_PYTHON_INTERFACE=ON" \
    "$VENV/bin/python" -m pip install --no-build-isolation --no-binary libtsid libtsid==1.10.0
"$VENV/bin/python" -c "import tsid; print('tsid', tsid.__file__)"
