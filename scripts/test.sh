#!/usr/bin/env bash
# The test command: sets up the workspace if needed, checks the lint, the import rules and the
# types, runs the three test tiers.
#   scripts/test.sh                 everything: pyproject's testpaths (tests/ and every package's test/)
#   scripts/test.sh tests/core      one tier; any pytest arguments are passed on
#   scripts/test.sh --busy-core ... the same while an unrelated process keeps one core busy
#                                   (python3 -c 'while True: pass', killed when the run ends)
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
busy=0
args=()
for a in "$@"; do
    if [[ "$a" == "--busy-core" ]]; then busy=1; else args+=("$a"); fi
done
"$repo/scripts/setup.sh"
cd "$repo"
echo "[test] ruff check and ruff format --check"
.venv/bin/ruff check .
.venv/bin/ruff format --check .
echo "[test] lint-imports (the package layout's dependency rules, pyproject.toml)"
.venv/bin/lint-imports --no-cache
echo "[test] mypy (pyproject.toml; strict for the packages listed there)"
.venv/bin/mypy
if [[ $busy -eq 0 ]]; then
    echo "[test] pytest"
    exec .venv/bin/python -m pytest "${args[@]}"
fi
hog_pid=""
stop_hog() {
    if [[ -n "$hog_pid" ]]; then
        kill "$hog_pid" 2>/dev/null || true
        wait "$hog_pid" 2>/dev/null || true
        hog_pid=""
    fi
}
trap stop_hog EXIT
trap 'stop_hog; exit 130' INT
trap 'stop_hog; exit 143' TERM
hog="$(command -v python3 || echo .venv/bin/python)"
"$hog" -c 'while True: pass' &
hog_pid=$!
# Should this script itself be killed (SIGKILL runs no trap), a guardian ends the hog with it.
( while kill -0 $$ 2>/dev/null; do sleep 1; done; kill "$hog_pid" 2>/dev/null ) &
echo "[test] --busy-core: CPU hog pid $hog_pid keeps one core busy during the run"
echo "[test] pytest"
rc=0
.venv/bin/python -m pytest "${args[@]}" || rc=$?
stop_hog
exit "$rc"
