"""Bags into numpy arrays, one small dataclass per topic (no rclpy, no pandas).

Types come from the schemas embedded in the bag (rosbags' ``AnyReader`` builds its type store
from them and checks each against its recorded RIHS01 hash), so a bag of custom messages reads
on a machine without those packages. Times come from the MCAP records themselves (rosbags does
not expose ``publish_time``)::

    arrays = read_bag("runs/x/bag", topics=["/slidercrank/joint_states"])
    js = arrays["/slidercrank/joint_states"]
    js.stamp                  # header stamps [s], float64
    js["position.crank"]      # JointState position of the joint named "crank" [rad]
    rl = arrays["/slidercrank/rod_load"]
    rl["force.x"]             # WrenchStamped wrench.force.x [N] (a unique suffix is enough)

Field naming (flattening): nested fields are joined with ``.``; ``builtin_interfaces/Time``
fields become float seconds; numeric arrays in a message that also has a ``name`` string list of
the same length (JointState) are keyed by name (``position.<name>``), other numeric arrays by
index (``field[i]``); strings are left out; ``header`` becomes ``stamp_ns``/``stamp``. Missing
values (a joint absent from one message, a shorter array) are NaN.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader

from slidercrank_bag.playback import bag_mcap_files

Progress = Callable[[int, int], None]
"""``progress(messages_done, messages_total)``."""

_TIME = "builtin_interfaces/msg/Time"


@dataclass(slots=True)
class TopicArrays:
    """All messages of one topic as columns (one row per message, in log-time order)."""

    topic: str
    msgtype: str
    log_time: np.ndarray
    """Receive time [ns], int64."""
    publish_time: np.ndarray
    """Send time [ns], int64."""
    stamp_ns: np.ndarray
    """``header.stamp`` [ns], int64; -1 for a type without header."""
    fields: dict[str, np.ndarray] = field(default_factory=dict)
    """Flattened numeric fields, float64 (see the module docstring for the names)."""

    def __len__(self) -> int:
        return int(self.log_time.shape[0])

    @property
    def stamp(self) -> np.ndarray:
        """``header.stamp`` [s], float64 (NaN without header)."""
        return np.where(self.stamp_ns >= 0, self.stamp_ns * 1e-9, np.nan)

    def key(self, name: str) -> str:
        """The field name that is ``name`` or ends with ``.name``.

        :raises KeyError: when none or several fields match.
        """
        if name in self.fields:
            return name
        hits = [k for k in self.fields if k.endswith("." + name)]
        if len(hits) != 1:
            what = "no field" if not hits else f"several fields {hits}"
            raise KeyError(f"{self.topic}: {what} match {name!r}; fields: {sorted(self.fields)}")
        return hits[0]

    def __getitem__(self, name: str) -> np.ndarray:
        return self.fields[self.key(name)]


def _is_msg(value: object) -> bool:
    return hasattr(value, "__dataclass_fields__")


def flatten_message(
    msg: object, prefix: str = "", out: dict[str, float] | None = None
) -> dict[str, float]:
    """The numeric content of a rosbags message as ``{dotted.path: float}``."""
    out = {} if out is None else out
    names = getattr(msg, "name", None)
    names = names if isinstance(names, list) and all(isinstance(n, str) for n in names) else None
    for fname in msg.__dataclass_fields__:  # type: ignore[attr-defined]
        if fname.startswith("__"):
            continue
        value = getattr(msg, fname)
        path = prefix + fname
        if _is_msg(value):
            if getattr(value, "__msgtype__", "") == _TIME:
                out[path] = value.sec + value.nanosec * 1e-9
            else:
                flatten_message(value, path + ".", out)
        elif isinstance(value, bool | int | float | np.number | np.bool_):
            out[path] = float(value)
        elif isinstance(value, np.ndarray) and value.dtype.kind in "biuf":
            if names is not None and len(names) == len(value):
                for n, x in zip(names, value, strict=True):
                    out[f"{path}.{n}"] = float(x)
            else:
                for i, x in enumerate(value):
                    out[f"{path}[{i}]"] = float(x)
        elif isinstance(value, list) and value and _is_msg(value[0]):
            for i, item in enumerate(value):
                flatten_message(item, f"{path}[{i}].", out)
    return out


class _Columns:
    """Row-wise dicts into NaN-padded columns without a second pass."""

    def __init__(self) -> None:
        self.n = 0
        self.cols: dict[str, list[float]] = {}

    def add(self, row: dict[str, float]) -> None:
        for k, v in row.items():
            col = self.cols.get(k)
            if col is None:
                col = self.cols[k] = [np.nan] * self.n
            col.append(v)
        self.n += 1
        for col in self.cols.values():
            if len(col) < self.n:
                col.append(np.nan)

    def arrays(self) -> dict[str, np.ndarray]:
        return {k: np.asarray(v, dtype=np.float64) for k, v in self.cols.items()}


def read_bag(
    path: Path | str,
    topics: Iterable[str] | None = None,
    progress: Progress | None = None,
    progress_every: int = 10_000,
) -> dict[str, TopicArrays]:
    """Read the topics of a bag (directory or .mcap file) into :class:`TopicArrays`.

    :param topics: topics to read (default: all).
    :param progress: called every ``progress_every`` messages and at the end.
    :raises BagError: for a missing or unfinished bag.
    """
    path = Path(path)
    files = bag_mcap_files(path)
    wanted = set(topics) if topics is not None else None
    with AnyReader([path]) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        if wanted is not None and (missing := wanted - set(types)):
            raise KeyError(f"topics {sorted(missing)} are not in the bag; it has {sorted(types)}")
        chosen = set(types) if wanted is None else wanted
        total = sum(c.msgcount for c in reader.connections if c.topic in chosen)
        deserialize = reader.typestore.deserialize_cdr
        times: dict[str, tuple[list[int], list[int], list[int]]] = {t: ([], [], []) for t in chosen}
        cols = {t: _Columns() for t in chosen}
        done = 0
        with ExitStack() as stack:
            for f in files:
                r = make_reader(stack.enter_context(open(f, "rb")))
                for _, channel, m in r.iter_messages(topics=sorted(chosen), log_time_order=True):
                    topic = channel.topic
                    msg = deserialize(m.data, types[topic])
                    row = flatten_message(msg)
                    header = getattr(msg, "header", None)
                    stamp = -1
                    if header is not None and _is_msg(header) and hasattr(header, "stamp"):
                        stamp = header.stamp.sec * 1_000_000_000 + header.stamp.nanosec
                        row = {k: v for k, v in row.items() if not k.startswith("header.")}
                    lt, pt, st = times[topic]
                    lt.append(m.log_time)
                    pt.append(m.publish_time)
                    st.append(stamp)
                    cols[topic].add(row)
                    done += 1
                    if progress is not None and done % progress_every == 0:
                        progress(done, total)
        if progress is not None:
            progress(done, total)
    return {
        t: TopicArrays(
            topic=t,
            msgtype=types[t],
            log_time=np.asarray(times[t][0], dtype=np.int64),
            publish_time=np.asarray(times[t][1], dtype=np.int64),
            stamp_ns=np.asarray(times[t][2], dtype=np.int64),
            fields=cols[t].arrays(),
        )
        for t in sorted(chosen)
    }
