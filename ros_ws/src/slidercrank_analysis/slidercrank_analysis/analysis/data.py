"""One run's data as columns: the plant's samples, the controller's events and commands, status.

Plain numpy, no rclpy. :mod:`.bag` builds a :class:`RunData` from a bag,
:func:`run_data_from_samples` from the offline lockstep loop (:mod:`slidercrank_analysis.lockstep`),
so a bag of a lockstep run and the same run offline give the same arrays.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from operator import attrgetter
from typing import Any

import numpy as np
import numpy.typing as npt

from slidercrank_controller.turning_points import Side
from slidercrank_interface.names import DEFAULT_NAMESPACE
from slidercrank_interface.sample import Sample
from slidercrank_model._fastcore import sample_columns
from slidercrank_model.physical_params import PlantParams

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

#: Sides of a turning point, as ``slidercrank_msgs/TurningPoint.SIDE_*`` (the controller's
#: :class:`~slidercrank_controller.turning_points.Side`).
SIDE_BDC = int(Side.BDC)
SIDE_TDC = int(Side.TDC)

EMPTY = np.zeros(0)
"""An empty float column (copy it before handing it out)."""


def mean_or_nan(a: FloatArray) -> float:
    """Mean of a column; NaN when empty."""
    return float(np.mean(a)) if a.size else math.nan


def max_or_nan(a: FloatArray) -> float:
    """Max of a column; NaN when empty."""
    return float(np.max(a)) if a.size else math.nan


@dataclass(frozen=True)
class SampleArrays:
    """The plant's samples as columns, SI units (one row per sample, time ascending)."""

    t: FloatArray
    """Sample time [s] from the first sample (header stamp; simulated time in lockstep)."""
    theta: FloatArray
    """Crank angle, unwrapped [rad] (0 at TDC)."""
    theta_dot: FloatArray
    """Crank angular velocity [rad/s]."""
    x_p: FloatArray
    """Piston position [m] (0 at half stroke, +r at TDC)."""
    v_p: FloatArray
    """Piston velocity [m/s]."""
    force: FloatArray
    """Actuator force applied during the step that ended at this sample [N]."""
    rod_load_x: FloatArray
    """Rod load on the piston along x [N]."""
    rod_load_y: FloatArray
    """Rod load on the piston along y [N]."""

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def rod_load(self) -> FloatArray:
        """Rod load magnitude [N]."""
        return np.hypot(self.rod_load_x, self.rod_load_y)

    def between(self, t0: float, t1: float) -> SampleArrays:
        """The samples with ``t0 <= t <= t1``."""
        m = (self.t >= t0) & (self.t <= t1)
        return SampleArrays(*(getattr(self, f)[m] for f in _SAMPLE_FIELDS))


_SAMPLE_FIELDS = ("t", "theta", "theta_dot", "x_p", "v_p", "force", "rod_load_x", "rod_load_y")
#: The field order of the compiled ``sample_columns`` rows (the Sample's own).
_ROW_FIELDS = ("t", "theta", "theta_dot", "x_p", "v_p", "rod_load_x", "rod_load_y", "force")


@dataclass(frozen=True)
class TurningPointArrays:
    """Turning points of the piston as columns (one row per turning point, time ascending)."""

    t: FloatArray
    """Time of the turning point [s]."""
    side: IntArray
    """:data:`SIDE_BDC` (piston at its negative extreme) or :data:`SIDE_TDC`."""
    x_p: FloatArray
    """Piston position there [m]."""
    theta: FloatArray
    """Crank angle there [rad]."""
    rod_load: FloatArray
    """Rod load magnitude there [N]."""
    rod_load_x: FloatArray
    """Axial rod load there [N]."""
    frequency: FloatArray
    """1 / (time since the previous turning point of the same side) [Hz]; NaN when unknown."""
    rotating: BoolArray | None = None
    """The controller's rotation flag there (events only)."""
    pulse_positive: FloatArray | None = None
    """Positive pulse height the controller chose there [N] (events only)."""
    pulse_negative: FloatArray | None = None
    """Negative pulse height the controller chose there [N] (events only)."""
    source: str = "samples"
    """'events' (the controller's TurningPoint messages) or 'samples' (found here)."""

    def __len__(self) -> int:
        return int(self.t.shape[0])


@dataclass(frozen=True)
class CommandArrays:
    """The controller's actuator commands as columns."""

    t: FloatArray
    """Command stamp [s] (controller clock)."""
    sample_t: FloatArray
    """Stamp of the sample the command answers [s]."""
    sequence: IntArray
    """The sender's sequence number [-]."""
    force: FloatArray
    """Commanded force [N]."""

    def __len__(self) -> int:
        return int(self.t.shape[0])


@dataclass(frozen=True)
class StatusArrays:
    """A status topic (plant or controller) as columns: stamp plus numeric fields."""

    t: FloatArray
    """Status stamp [s]."""
    fields: dict[str, FloatArray]
    """Numeric fields by message field name."""
    text: dict[str, str] = field(default_factory=dict)
    """Text fields of the last message, where known (e.g. ``clock_mode``)."""

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def last(self, name: str) -> float:
        """The field's value in the last message (NaN when absent or empty)."""
        col = self.fields.get(name)
        return float(col[-1]) if col is not None and col.size else math.nan


@dataclass(frozen=True)
class RunData:
    """Everything the analysis reads of one run."""

    samples: SampleArrays
    """The plant's samples (JointState paired with WrenchStamped by stamp)."""
    params: PlantParams = field(default_factory=PlantParams)
    """Mechanism parameters of the run (Table 1 unless the bag says otherwise)."""
    turning_points: TurningPointArrays | None = None
    """The controller's turning-point events (None when not recorded)."""
    commands: CommandArrays | None = None
    """The controller's commands (None when not recorded)."""
    plant_status: StatusArrays | None = None
    """``plant_status`` messages (None when not recorded)."""
    controller_status: StatusArrays | None = None
    """``controller_status`` messages (None when not recorded)."""
    recorded: dict[str, int] = field(default_factory=dict)
    """Messages in the bag per topic (the recorder's count)."""
    topic_stamps: dict[str, IntArray] = field(default_factory=dict)
    """Header stamps [ns] per sensor/command/status topic, for the loss accounting (as recorded)."""
    topic_sequences: dict[str, IntArray] = field(default_factory=dict)
    """The sender's own numbering per topic where messages carry one, from 0 (commands'
    ``sequence``, turning points' ``index``), for the loss accounting (as recorded)."""
    time_origin_ns: int = 0
    """Stamp [ns] every time [s] of the run counts from: the plant's first sample."""
    time_origin: str = "the first sample"
    """What ``time_origin_ns`` is: the plant's first sample (known from its status also when
    the recording started later), else the first recorded sample."""
    plant_first_stamp_ns: int | None = None
    """Stamp of the plant's first sample [ns] from its status (None: no status recorded)."""
    namespace: str = DEFAULT_NAMESPACE
    """Namespace of the plant's topics."""
    controller_namespace: str = ""
    """Namespace of the controller's topics ('': the plant's)."""
    recorder_summary: dict[str, Any] | None = None
    """The recorder's own per-topic summary, if the bag holds it."""
    custom_data: dict[str, str] = field(default_factory=dict)
    """The bag's ``custom_data`` (how it was made)."""


def truncate(run: RunData, t_end: float) -> RunData:
    """The run up to ``t_end`` [s]: samples, turning points and commands (by the sample they
    answer) no later than that; status topics and counts are kept as they are."""
    tps = run.turning_points
    if tps is not None:
        m = tps.t <= t_end
        tps = dataclasses.replace(
            tps,
            **{
                f.name: getattr(tps, f.name)[m]
                for f in dataclasses.fields(tps)
                if isinstance(getattr(tps, f.name), np.ndarray)
            },
        )
    cmd = run.commands
    if cmd is not None:
        m = cmd.sample_t <= t_end
        cmd = CommandArrays(cmd.t[m], cmd.sample_t[m], cmd.sequence[m], cmd.force[m])
    return dataclasses.replace(
        run, samples=run.samples.between(-math.inf, t_end), turning_points=tps, commands=cmd
    )


def run_data_from_samples(
    samples: Sequence[Any],
    commands: Sequence[float] | None,
    events: Sequence[Any] | None,
    params: PlantParams,
) -> RunData:
    """A :class:`RunData` from lists of samples, the answer to each and turning-point events.

    :param samples: :class:`slidercrank_interface.sample.Sample` objects, time ascending.
    :param commands: the force commanded in answer to each sample [N] (None: not known).
    :param events: the controller's turning-point events (None: not known).
    :param params: the mechanism parameters.
    """
    arrays = _sample_arrays(samples)
    cmd = None
    if commands is not None:
        n = min(len(commands), len(arrays))
        cmd = CommandArrays(
            arrays.t[:n].copy(),
            arrays.t[:n].copy(),
            np.arange(n, dtype=np.int64),
            np.asarray(commands[:n], dtype=float),
        )
    tps = _tp_from_events(list(events)) if events is not None else None
    return RunData(samples=arrays, params=params, turning_points=tps, commands=cmd)


def _sample_arrays(samples: Sequence[Any]) -> SampleArrays:
    # A list of Samples: their slots read in C (a sixth of a study task's CPU by attribute
    # access, docs/benchmarks-offline.md), the same floats.
    rows = sample_columns(samples, Sample) if isinstance(samples, list) else None
    if rows is not None:
        block = np.frombuffer(rows, float).reshape(len(samples), len(_ROW_FIELDS))
        column = dict(zip(_ROW_FIELDS, block.T, strict=True))
        return SampleArrays(*(np.ascontiguousarray(column[f]) for f in _SAMPLE_FIELDS))
    # Any other sequence of sample-like objects: one column at a time (np.fromiter), a third
    # less CPU than rows of tuples (scripts/bench_analysis.py), the same floats.
    n_s = len(samples)
    return SampleArrays(
        *(np.fromiter(map(attrgetter(f), samples), float, n_s) for f in _SAMPLE_FIELDS)
    )


def _tp_from_events(events: list[Any]) -> TurningPointArrays:
    tp = [e.turning_point for e in events]

    def col(get: Callable[[Any], float], dtype: Any = float) -> npt.NDArray[Any]:
        return np.asarray([get(x) for x in tp], dtype=dtype)

    freq = col(lambda x: x.frequency)
    return TurningPointArrays(
        t=col(lambda x: x.t),
        side=col(lambda x: int(x.side), np.int64),
        x_p=col(lambda x: x.x_p),
        theta=col(lambda x: x.theta),
        rod_load=col(lambda x: x.rod_load),
        rod_load_x=col(lambda x: x.rod_load_x),
        frequency=np.where(freq > 0.0, freq, np.nan),
        rotating=np.asarray([e.rotating for e in events], dtype=bool),
        pulse_positive=np.asarray([e.pulse_height_positive for e in events], dtype=float),
        pulse_negative=np.asarray([e.pulse_height_negative for e in events], dtype=float),
        source="events",
    )
