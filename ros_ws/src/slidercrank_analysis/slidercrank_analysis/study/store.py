"""A study's output folder: one Parquet part per finished task, a record per failed one, and the
results table of the whole study (resumable: a re-run skips the tasks already there)."""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from slidercrank_analysis.study.spec import Study, Task


class Store:
    """A study's output folder: ``parts/<task id>.parquet`` per finished task, ``failed/`` per
    failed one, ``results.parquet`` (every finished task of the study, in task order) at the end.
    """

    def __init__(self, out: Path) -> None:
        self.out = out
        self.parts = out / "parts"
        self.failed = out / "failed"
        self.parts.mkdir(parents=True, exist_ok=True)
        self.failed.mkdir(parents=True, exist_ok=True)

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
