"""``python -m slidercrank_analysis.study``: the ``slidercrank-study`` command."""

import sys

from slidercrank_analysis.study.cli import main

sys.exit(main())
