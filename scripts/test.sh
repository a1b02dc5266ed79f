#!/usr/bin/env bash
# The test command: sets up the workspace if needed, checks the lint, the import rules and the
# types, runs the three test tiers.
#   scripts/test.sh                 everything (core, nodes, graph)
#   scripts/test.sh tests/core      one tier; any pytest arguments are passed on
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$repo/scripts/setup.sh"
cd "$repo"
echo "[test] ruff check and ruff format --check"
.venv/bin/ruff check .
.venv/bin/ruff format --check .
echo "[test] lint-imports (the package layout's dependency rules, pyproject.toml)"
.venv/bin/lint-imports --no-cache
echo "[test] mypy (pyproject.toml; strict for the packages listed there)"
.venv/bin/mypy
echo "[test] pytest"
exec .venv/bin/python -m pytest "${@:-tests}"
