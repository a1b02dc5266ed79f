"""A study's output folder: one Parquet part per finished task, a record per failed one, and the
results table of the whole study (resumable: a re-run skips the tasks already there)."""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from slidercrank_analysis.study.spec import Study, Task

#: The study file, as run, in its output folder: what identifies the folder's study.
STUDY_FILE = "study.yaml"


class StudyFolderError(ValueError):
    """The output folder cannot take this study's results (the message says why and what to do)."""


def _existing_parent(path: Path) -> Path:
    p = path.absolute()
    while not p.exists():
        p = p.parent
    return p


class Store:
    """A study's output folder: ``parts/<task id>.parquet`` per finished task, ``failed/`` per
    failed one, ``results.parquet`` (every finished task of the study, in task order) at the end.
    """

    def __init__(self, out: Path) -> None:
        self.out = out
        self.parts = out / "parts"
        self.failed = out / "failed"

    def check(self, study: Study) -> str:
        """Whether ``study`` may write here: refuse another study's folder, or a folder that is
        not a study's (nothing is created or changed).

        :returns: '' for a new folder, else what resuming keeps.
        :raises StudyFolderError: another study's folder, not a study folder, or not writable.
        """
        fresh = f"choose another --out, or remove {self.out} to start afresh"
        mine = self.out / STUDY_FILE
        if self.out.exists() and not self.out.is_dir():
            raise StudyFolderError(f"--out {self.out} is a file, not a folder")
        if mine.is_file():
            try:
                other = yaml.safe_load(mine.read_text(encoding="utf-8")) or {}
            except (OSError, yaml.YAMLError) as exc:
                raise StudyFolderError(f"{mine}: unreadable ({exc}); {fresh}") from None
            name = other.get("study") if isinstance(other, dict) else None
            if name != study.name:
                raise StudyFolderError(
                    f"{self.out} holds the results of study {name!r}, not {study.name!r} "
                    f"(its {STUDY_FILE}); {fresh}"
                )
        elif self.out.is_dir() and any(self.out.iterdir()):
            raise StudyFolderError(f"{self.out} is not empty and holds no study; {fresh}")
        parent = self.out if self.out.is_dir() else _existing_parent(self.out)
        if not os.access(parent, os.W_OK | os.X_OK):
            raise StudyFolderError(f"--out {self.out}: {parent} is not writable")
        if not mine.is_file():
            return ""
        same = mine.read_text(encoding="utf-8") == study.path.read_text(encoding="utf-8")
        return "the same study file" if same else "the same study (its file changed)"

    def create(self, study: Study) -> None:
        """Create the folder (``parts/``, ``failed/``) and keep the study file in it."""
        self.parts.mkdir(parents=True, exist_ok=True)
        self.failed.mkdir(parents=True, exist_ok=True)
        (self.out / STUDY_FILE).write_text(study.path.read_text(encoding="utf-8"))

    def done(self) -> set[str]:
        """Ids of the tasks whose results are on disk."""
        ids = {p.stem for p in self.parts.glob("*.parquet")}
        results = self.out / "results.parquet"
        if results.exists():
            import pyarrow.parquet as pq

            ids.update(pq.read_table(results, columns=["task_id"]).column("task_id").to_pylist())
        return ids

    def write(self, task: Task, result: Mapping[str, Any]) -> None:
        """Write one task's row (atomically: a killed study leaves no half file)."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        if "error" in result:
            record = {
                "task": task.index,
                "task_id": task.id,
                "labels": task.labels,
                "error": result["error"],
                "traceback": result["traceback"],
                "params": task.spec["params"],
            }
            tmp = self.failed / f".{task.id}.json.tmp"
            tmp.write_text(json.dumps(record, indent=1, default=repr) + "\n")
            os.replace(tmp, self.failed / f"{task.id}.json")
            return
        row = {"task": task.index, "task_id": task.id, **task.labels, **result}
        tmp = self.parts / f".{task.id}.parquet.tmp"
        pq.write_table(pa.Table.from_pylist([row]), tmp)
        os.replace(tmp, self.parts / f"{task.id}.parquet")
        (self.failed / f"{task.id}.json").unlink(missing_ok=True)

    def failures(self, ids: set[str]) -> list[dict[str, Any]]:
        """The failure records of the given task ids."""
        out = []
        for f in sorted(self.failed.glob("*.json")):
            if f.stem in ids:
                out.append(json.loads(f.read_text()))
        return sorted(out, key=lambda r: r["task"])

    def collect(self, study: Study) -> Any:
        """Every finished task of ``study`` as one table in task order, written to
        ``results.parquet``; the part files it holds are removed afterwards."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        wanted = {t.id: t for t in study.tasks}
        rows: dict[str, dict[str, Any]] = {}
        results = self.out / "results.parquet"
        if results.exists():
            for r in pq.read_table(results).to_pylist():
                rows[r["task_id"]] = r
        parts = sorted(self.parts.glob("*.parquet"))
        for p in parts:
            for r in pq.read_table(p).to_pylist():
                rows[r["task_id"]] = r
        keep = [rows[i] for i in sorted(rows, key=lambda i: rows[i]["task"]) if i in wanted]
        for r in keep:  # index as in this study (another study may have written the row)
            r["task"] = wanted[r["task_id"]].index
        keep.sort(key=lambda r: r["task"])
        table = pa.Table.from_pylist(keep) if keep else pa.table({"task": pa.array([], pa.int64())})
        tmp = self.out / ".results.parquet.tmp"
        pq.write_table(table, tmp)
        os.replace(tmp, results)
        for p in parts:
            p.unlink(missing_ok=True)
        return table
