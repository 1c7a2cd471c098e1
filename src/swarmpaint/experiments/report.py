"""Mission reports: follow a fleet's states tick by tick and sum them up (paper IV measures).

:class:`MissionRecorder` takes every :class:`~swarmpaint.swarm.fleet.FleetState` of a mission and
keeps two things of fixed size, however long the mission runs (a live session may run for hours):

- :class:`MissionStats`, exact running figures over every tick (counts, sums, minimum, maximum);
- a decimated trace for the plots: at most :func:`trace_capacity` ticks of positions, goals and
  phases, in arrays allocated once. When it is full every other sample is dropped and from then
  on only every second tick is taken (the stride doubles), so the trace always spans the whole
  mission at an even spacing of ``stride`` ticks.

:meth:`MissionRecorder.finish` gives a :class:`MissionRecord` (the trace as stacked arrays plus
the stats), which :func:`summarize` turns into the ``report.json`` figures and
:mod:`swarmpaint.experiments.plots` into pictures. Definitions:

- ``separation_violations``: (tick, pair) occurrences of two drones closer than the safety distance;
- ``geofence_violations``: (tick, drone) occurrences of a drone outside the geofence (the zone inset
  by its margin on walls and ceiling; the floor is z = 0);
- tracking error: distance from each drone to its commanded slot on the path, while the path clock
  runs (the approach to the path's start is not counted).
"""

from __future__ import annotations

import json
import math
from collections import deque
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from swarmpaint.config import ZoneConfig
from swarmpaint.errors import FlightError, InputDataError
from swarmpaint.files import write_text
from swarmpaint.swarm.fleet import FleetPhase, FleetState
from swarmpaint.swarm.safety import count_close_pairs, outside_geofence

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

TRACE_MAX_TICKS = 4096
"""Most ticks the plot trace holds (a 50 Hz mission of up to 82 s is kept whole)."""
TRACE_MAX_DRONE_TICKS = 400_000
"""Most (tick, drone) samples the plot trace holds: about 19 MB of positions and goals."""
TRACE_MIN_TICKS = 64
"""Fewest ticks the plot trace holds, however large the swarm."""
PATHS_KEPT = 4
"""Most commanded centre paths kept for the record (the latest ones)."""

_PHASES: tuple[FleetPhase, ...] = tuple(FleetPhase)
_PHASE_CODE = {phase: code for code, phase in enumerate(_PHASES)}


def trace_capacity(n_drones: int) -> int:
    """Ticks the plot trace of an ``n_drones`` mission holds at most."""
    by_size = TRACE_MAX_DRONE_TICKS // max(n_drones, 1)
    return int(min(TRACE_MAX_TICKS, max(TRACE_MIN_TICKS, by_size)))


@dataclass
class Running:
    """Count, sum, sum of squares and extremes of a stream of numbers: exact, O(1) memory."""

    count: int = 0
    total: float = 0.0
    total_sq: float = 0.0
    low: float = math.inf
    high: float = -math.inf

    def add(self, values: npt.ArrayLike) -> None:
        """Take in one number or an array of them."""
        v = np.asarray(values, dtype=np.float64).ravel()
        if v.size == 0:
            return
        self.count += int(v.size)
        self.total += float(v.sum())
        self.total_sq += float(np.dot(v, v))
        self.low = min(self.low, float(v.min()))
        self.high = max(self.high, float(v.max()))

    @property
    def mean(self) -> float:
        """Mean; NaN before any value."""
        return self.total / self.count if self.count else math.nan

    @property
    def rms(self) -> float:
        """Root mean square; NaN before any value."""
        return math.sqrt(self.total_sq / self.count) if self.count else math.nan

    @property
    def span(self) -> float:
        """``high - low``; NaN before any value."""
        return self.high - self.low if self.count else math.nan


@dataclass
class MissionStats:
    """Exact figures over every tick of a mission, updated tick by tick in constant memory."""

    ticks: int = 0
    first_time_s: float = math.nan
    last_time_s: float = math.nan
    min_separation_m: float = math.inf
    """Smallest distance between two drones over the mission [m]; inf for one drone."""
    separation_violations: int = 0
    geofence_violations: int = 0
    tracking_error_m: Running = field(default_factory=Running)
    """Every drone's distance to its slot, every tick the path clock runs [m]."""
    phases_seen: list[str] = field(default_factory=list)
    """Fleet phase names in the order they first occurred (at most one per phase)."""
    last_phase: str = ""
    drones_withdrawn: int = 0
    """Most drones out of the fleet's control at once (lost links, low batteries)."""

    @property
    def duration_s(self) -> float:
        """Fleet time from the first to the last tick [s]."""
        return self.last_time_s - self.first_time_s if self.ticks else 0.0

    def add(self, state: FleetState, close_pairs: int, outside: int, tracking: bool) -> None:
        """Take in one tick."""
        if not self.ticks:
            self.first_time_s = state.time_s
        self.ticks += 1
        self.last_time_s = state.time_s
        self.min_separation_m = min(self.min_separation_m, float(state.min_separation_m))
        self.separation_violations += close_pairs
        self.geofence_violations += outside
        if tracking:
            self.tracking_error_m.add(np.linalg.norm(state.positions_m - state.goals_m, axis=1))
        if state.withdrawn is not None:
            self.drones_withdrawn = max(self.drones_withdrawn, int(state.withdrawn.sum()))
        phase = state.phase.value
        if phase not in self.phases_seen:
            self.phases_seen.append(phase)
        self.last_phase = phase


@dataclass(frozen=True)
class MissionRecord:
    """A mission's trace, ``k`` sampled ticks of ``n`` drones (every ``stride``-th tick), and
    its exact :class:`MissionStats`."""

    time_s: FloatArray
    """``(k,)`` fleet time [s]."""
    phase: tuple[str, ...]
    """``k`` fleet phase names."""
    positions_m: FloatArray
    """``(k, n, 3)`` [m; world frame]."""
    goals_m: FloatArray
    """``(k, n, 3)`` commanded positions [m]."""
    airborne: BoolArray
    """``(k, n)``."""
    min_separation_m: FloatArray
    """``(k,)`` smallest distance between two drones [m]."""
    close_pairs: npt.NDArray[np.int64]
    """``(k,)`` pairs closer than the safety distance."""
    outside_geofence: npt.NDArray[np.int64]
    """``(k,)`` drones outside the geofence."""
    tracking: BoolArray
    """``(k,)`` True while a path's clock runs (tracking error counts)."""
    paths_m: tuple[FloatArray, ...]
    """The latest centre paths ``(m, 3)`` commanded (at most :data:`PATHS_KEPT`), in order."""
    phases_completed: tuple[str, ...]
    safety_distance_m: float
    zone: ZoneConfig
    stats: MissionStats = field(default_factory=MissionStats)
    """Exact figures over every tick, sampled or not."""
    stride: int = 1
    """The trace holds every ``stride``-th tick."""

    @property
    def n_drones(self) -> int:
        """Number of drones."""
        return int(self.positions_m.shape[1])

    @property
    def tracking_error_m(self) -> FloatArray:
        """``(k, n)`` distance from each drone to its goal [m]; NaN where not tracking."""
        error: FloatArray = np.linalg.norm(self.positions_m - self.goals_m, axis=2)
        error[~self.tracking] = np.nan
        return error


class _Trace:
    """Ticks sampled every ``stride``, in arrays of ``capacity`` allocated on the first tick."""

    def __init__(self, n_drones: int, capacity: int) -> None:
        c = capacity
        self.capacity = c
        self.stride = 1
        self.count = 0
        self.time_s = np.zeros(c)
        self.phase = np.zeros(c, dtype=np.int8)
        self.positions_m = np.zeros((c, n_drones, 3))
        self.goals_m = np.zeros((c, n_drones, 3))
        self.airborne = np.zeros((c, n_drones), dtype=bool)
        self.min_separation_m = np.zeros(c)
        self.close_pairs = np.zeros(c, dtype=np.int64)
        self.outside = np.zeros(c, dtype=np.int64)
        self.tracking = np.zeros(c, dtype=bool)
        self.last_tick = -1

    def _arrays(self) -> tuple[npt.NDArray[Any], ...]:
        return (
            self.time_s, self.phase, self.positions_m, self.goals_m, self.airborne,
            self.min_separation_m, self.close_pairs, self.outside, self.tracking,
        )  # fmt: skip

    def add(self, tick: int, state: FleetState, close: int, outside: int, tracking: bool) -> None:
        """Store tick number ``tick`` if it falls on the stride (halving the trace when full)."""
        if tick % self.stride:
            return
        if self.count == self.capacity:
            self._halve()
            if tick % self.stride:
                return
        i = self.count
        self.time_s[i] = state.time_s
        self.phase[i] = _PHASE_CODE[state.phase]
        self.positions_m[i] = state.positions_m
        self.goals_m[i] = state.goals_m
        self.airborne[i] = state.airborne
        self.min_separation_m[i] = state.min_separation_m
        self.close_pairs[i], self.outside[i], self.tracking[i] = close, outside, tracking
        self.count += 1
        self.last_tick = tick

    def _halve(self) -> None:
        """Keep the samples on ticks that are multiples of twice the stride."""
        keep = (self.count + 1) // 2
        for a in self._arrays():
            a[:keep] = a[0 : self.count : 2].copy()
        self.count = keep
        self.stride *= 2

    def view(self, extra: tuple[Any, ...] | None) -> tuple[npt.NDArray[Any], ...]:
        """Copies of the filled part, plus one extra sample (the last tick) when given."""
        parts = tuple(a[: self.count].copy() for a in self._arrays())
        if extra is None:
            return parts
        return tuple(
            np.concatenate([p, np.asarray(e, dtype=p.dtype)[None]])
            for p, e in zip(parts, extra, strict=True)
        )


@dataclass
class MissionRecorder:
    """Follows fleet states and completed phase names for one mission, in bounded memory.

    ``trace_ticks`` caps the plot trace (default :func:`trace_capacity` of the swarm size).
    """

    safety_distance_m: float
    zone: ZoneConfig
    trace_ticks: int | None = None
    stats: MissionStats = field(default_factory=MissionStats)
    _trace: _Trace | None = None
    _last: tuple[Any, ...] | None = None
    _paths: deque[FloatArray] = field(default_factory=lambda: deque(maxlen=PATHS_KEPT))
    _completed: list[str] = field(default_factory=list)

    def record(self, state: FleetState) -> None:
        """Take in one tick's state (with its separation and geofence counts).

        Pairs are counted only when the state's ``min_separation_m`` is below the safety distance.
        """
        close = 0
        if state.min_separation_m < self.safety_distance_m:
            close = count_close_pairs(state.positions_m, self.safety_distance_m)
        outside = int(np.count_nonzero(outside_geofence(state.positions_m, self.zone, 1e-6)))
        tracking = state.phase is FleetPhase.FOLLOWING_PATH and not state.approaching
        if self._trace is None:
            n = state.n_drones
            self._trace = _Trace(n, self.trace_ticks or trace_capacity(n))
        self._trace.add(self.stats.ticks, state, close, outside, tracking)
        self.stats.add(state, close, outside, tracking)
        self._last = (
            state.time_s, _PHASE_CODE[state.phase], state.positions_m, state.goals_m,
            state.airborne, state.min_separation_m, close, outside, tracking,
        )  # fmt: skip
        if state.path is not None and not any(p is state.path.points_m for p in self._paths):
            self._paths.append(state.path.points_m)

    def completed(self, phase_name: str) -> None:
        """Note that the mission phase ``phase_name`` finished."""
        if phase_name not in self._completed:
            self._completed.append(phase_name)

    @property
    def phases_completed(self) -> list[str]:
        """Names of the mission phases finished so far, in order."""
        return list(self._completed)

    @property
    def retained_ticks(self) -> int:
        """Ticks held in the plot trace now (never more than its capacity)."""
        return 0 if self._trace is None else self._trace.count

    def finish(self) -> MissionRecord:
        """The trace as stacked arrays (the last tick always included) and the stats."""
        trace = self._trace
        if trace is None:
            raise InputDataError(
                "no fleet state was recorded: the run stopped before its first control tick, "
                "so there is nothing to report"
            )
        extra = self._last if trace.last_tick != self.stats.ticks - 1 else None
        t, phase, pos, goals, air, sep, close, outside, tracking = trace.view(extra)
        return MissionRecord(
            time_s=t,
            phase=tuple(_PHASES[int(c)].value for c in phase),
            positions_m=pos,
            goals_m=goals,
            airborne=air,
            min_separation_m=sep,
            close_pairs=close,
            outside_geofence=outside,
            tracking=tracking,
            paths_m=tuple(self._paths),
            phases_completed=tuple(self._completed),
            safety_distance_m=self.safety_distance_m,
            zone=self.zone,
            stats=self.stats,
            stride=trace.stride,
        )


@contextmanager
def kept_on_failure(recorder: MissionRecorder) -> Iterator[None]:
    """Inside, a FlightError or a stop (Ctrl-C, a signal) leaves with the record flown so far
    attached (:func:`record_so_far`): a failed or stopped flight still gets its report."""
    try:
        yield
    except (FlightError, KeyboardInterrupt) as exc:
        if recorder.stats.ticks:
            exc.swarmpaint_record = recorder.finish()  # type: ignore[union-attr]
        raise


def record_so_far(exc: BaseException) -> MissionRecord | None:
    """The record that :func:`kept_on_failure` attached to ``exc``, if any."""
    record = getattr(exc, "swarmpaint_record", None)
    return record if isinstance(record, MissionRecord) else None


def summarize(record: MissionRecord, **extra: Any) -> dict[str, Any]:
    """The report figures of one mission (exact, from its stats), plus ``extra`` entries."""
    s = record.stats
    error = s.tracking_error_m
    return {
        "drones": record.n_drones,
        "duration_s": round(s.duration_s, 3),
        "min_separation_m": _finite_or_none(s.min_separation_m),
        "safety_distance_m": record.safety_distance_m,
        "separation_violations": s.separation_violations,
        "geofence_violations": s.geofence_violations,
        "drones_withdrawn": s.drones_withdrawn,
        "mean_tracking_error_m": _finite_or_none(error.mean),
        "max_tracking_error_m": _finite_or_none(error.high if error.count else math.nan),
        "rms_tracking_error_m": _finite_or_none(error.rms),
        "phases_completed": list(record.phases_completed),
        "zone_size_m": [record.zone.size_x_m, record.zone.size_y_m, record.zone.size_z_m],
        **extra,
    }


def write_report(path: str | Path, report: dict[str, Any]) -> Path:
    """Write ``report`` as indented JSON (creating the folder); returns the path."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    return write_text(out, json.dumps(report, indent=2) + "\n", "report")


def _finite_or_none(value: float) -> float | None:
    return round(value, 4) if math.isfinite(value) else None
