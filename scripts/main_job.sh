#!/usr/bin/env bash
# The main job: sets up the workspace if needed, then runs the full recorded emulation run
# (plant, controller and recorder as separate processes, the paper's closed-loop start-up from rest)
# and writes runs/<timestamp>/ with the bag and the report. Arguments go to `slidercrank-run main`
# (e.g. --lockstep, --duration 40); see `scripts/main_job.sh --help`.
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$repo/scripts/setup.sh"
cd "$repo"
exec .venv/bin/slidercrank-run main "$@"
