"""Run the scripts as written (``scripts/report.py BAG --out DIR``), not only as
``.venv/bin/python scripts/report.py``: imported first by every script, it re-runs the script
under the repository's ``.venv/bin/python`` when the interpreter that started it cannot import
the project (the shebang's ``python3`` is the system's).
"""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path

VENV_PYTHON = Path(__file__).resolve().parents[1] / ".venv" / "bin" / "python"
_GUARD = "SLIDERCRANK_SCRIPT_REEXEC"  # set across the exec: never loop

if importlib.util.find_spec("slidercrank_interface") is None:
    prog = Path(sys.argv[0]).name
    if os.environ.get(_GUARD) or not VENV_PYTHON.is_file():
        print(
            f"{prog}: the project is not installed for {sys.executable} and there is no "
            f"{VENV_PYTHON}: run scripts/setup.sh first",
            file=sys.stderr,
        )
        sys.exit(1)
    os.environ[_GUARD] = "1"
    os.execv(VENV_PYTHON, [str(VENV_PYTHON), *sys.orig_argv[1:]])
