#!/usr/bin/env bash
# The README's test command: set up .venv/ if needed, lint, run the whole test suite.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
bash "$root/scripts/setup_env.sh"
cd "$root"
.venv/bin/ruff check .
# The two real sample files: from ../shared/fixtures, the cache, or downloaded once. A missing one
# is not fatal here: its tests skip with the reason (and fail under CI=true).
.venv/bin/python scripts/get_test_data.py || [[ $? -eq 1 ]]
# pytest exits 5 when it collects no test: treat that as the failure it is.
.venv/bin/python -m pytest "$@" || { rc=$?; [[ $rc -eq 5 ]] && echo "pytest collected no tests" >&2; exit $rc; }
