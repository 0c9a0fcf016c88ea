#!/usr/bin/env bash
# Kernel-level tests with numba's bounds checking on (an out-of-bounds read raises
# IndexError instead of returning garbage).  A separate cache directory keeps these
# bounds-checked compilations out of the normal cache.  Called from .ci/run.
set -euo pipefail
cd "$(dirname "$0")/.."
PY="${PYTHON:-python}"
CACHE="${NUMBA_BOUNDSCHECK_CACHE:-${TMPDIR:-/tmp}/numba-cache-boundscheck}"
mkdir -p "$CACHE"
NUMBA_BOUNDSCHECK=1 NUMBA_CACHE_DIR="$CACHE" "$PY" -m pytest -q -p no:cacheprovider -n 2 --dist loadfile \
    tests/robot/test_kinematics.py tests/robot/test_dynamics.py tests/robot/test_validation.py \
    tests/sim/test_fidelity.py "$@"
