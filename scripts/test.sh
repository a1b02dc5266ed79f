#!/usr/bin/env bash
# The test command: sets up the workspace if needed, checks the lint, runs the three test tiers.
#   scripts/test.sh                 everything (core, nodes, graph)
#   scripts/test.sh tests/core      one tier; any pytest arguments are passed on
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$repo/scripts/setup.sh"
cd "$repo"
echo "[test] ruff check and ruff format --check"
.venv/bin/ruff check .
.venv/bin/ruff format --check .
echo "[test] pytest"
exec .venv/bin/python -m pytest "${@:-tests}"
