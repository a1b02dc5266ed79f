#!/usr/bin/env python3
"""Lines of Python files: all of them, and code (no blank, comment-only or docstring lines).

    cd ros_ws/src/slidercrank_rig_example && ../../../.venv/bin/python \
        ../../../scripts/count_lines.py slidercrank_rig_example/*.py
"""

from __future__ import annotations

import argparse
import ast
import sys
from pathlib import Path


def count(path: Path) -> tuple[int, int]:
    """(all lines, code lines) of one file."""
    src = path.read_text(encoding="utf-8")
    docstrings: set[int] = set()
    for node in ast.walk(ast.parse(src)):
        body = getattr(node, "body", None)
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef) and body:
            first = body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
                docstrings.update(range(first.lineno, (first.end_lineno or first.lineno) + 1))
    lines = src.splitlines()
    code = sum(
        1
        for i, line in enumerate(lines, 1)
        if line.strip() and not line.strip().startswith("#") and i not in docstrings
    )
    return len(lines), code


def main(argv: list[str]) -> int:
    """Print the table for the files named in ``argv``."""
    parser = argparse.ArgumentParser(prog="count_lines.py", description=__doc__.split("\n")[0])
    parser.add_argument("files", nargs="+", type=Path, help="Python files")
    args = parser.parse_args(argv)
    print(f"{'file':<44} {'lines':>6} {'code':>6}")
    for path in args.files:
        name = str(path)
        total, code = count(path)
        print(f"{name:<44} {total:>6} {code:>6}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
