"""Mission reports: record a fleet's states tick by tick and sum them up (paper IV measures).

:class:`MissionRecorder` stores every :class:`~swarmpaint.swarm.fleet.FleetState` of a mission
(positions, goals, phases) and the names of the mission phases completed; :meth:`finish` gives a
:class:`MissionRecord` of stacked arrays, which :func:`summarize` turns into the ``report.json``
figures and :mod:`swarmpaint.experiments.plots` into pictures. Definitions:

- ``separation_violations``: (tick, pair) occurrences of two drones closer than the safety distance;
- ``geofence_violations``: (tick, drone) occurrences of a drone outside the geofence (the zone inset
  by its margin on walls and ceiling; the floor is z = 0);
- tracking error: distance from each drone to its commanded slot on the path, while the path clock
  runs (the approach to the path's start is not counted).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from swarmpaint.config import ZoneConfig
from swarmpaint.errors import InputDataError
from swarmpaint.swarm.fleet import FleetPhase, FleetState
from swarmpaint.swarm.safety import count_close_pairs, outside_geofence

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


@dataclass(frozen=True)
class MissionRecord:
    """A mission's history: ``k`` ticks of ``n`` drones."""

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
    """Centre paths ``(m, 3)`` commanded during the mission, in order."""
    phases_completed: tuple[str, ...]
    safety_distance_m: float
    zone: ZoneConfig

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


@dataclass
class MissionRecorder:
    """Collects fleet states and completed phase names for one mission."""

    safety_distance_m: float
    zone: ZoneConfig
    _states: list[FleetState] = field(default_factory=list)
    _counts: list[tuple[int, int]] = field(default_factory=list)
    _paths: list[FloatArray] = field(default_factory=list)
    _completed: list[str] = field(default_factory=list)

    def record(self, state: FleetState) -> None:
        """Store one tick's state (with its separation and geofence counts).

        Pairs are counted only when the state's ``min_separation_m`` is below the safety distance.
        """
        self._states.append(state)
        close = 0
        if state.min_separation_m < self.safety_distance_m:
            close = count_close_pairs(state.positions_m, self.safety_distance_m)
        outside = int(np.count_nonzero(outside_geofence(state.positions_m, self.zone, 1e-6)))
        self._counts.append((close, outside))
        if state.path is not None and not any(p is state.path.points_m for p in self._paths):
            self._paths.append(state.path.points_m)

    def completed(self, phase_name: str) -> None:
        """Note that the mission phase ``phase_name`` finished."""
        self._completed.append(phase_name)

    @property
    def phases_completed(self) -> list[str]:
        """Names of the mission phases finished so far, in order."""
        return list(self._completed)

    def finish(self) -> MissionRecord:
        """The recorded history as stacked arrays."""
        if not self._states:
            raise InputDataError("no fleet state was recorded: call record(state) after each step")
        s = self._states
        counts = np.array(self._counts, dtype=np.int64).reshape(-1, 2)
        tracking = [st.phase is FleetPhase.FOLLOWING_PATH and not st.approaching for st in s]
        return MissionRecord(
            time_s=np.array([st.time_s for st in s]),
            phase=tuple(st.phase.value for st in s),
            positions_m=np.stack([st.positions_m for st in s]),
            goals_m=np.stack([st.goals_m for st in s]),
            airborne=np.stack([st.airborne for st in s]),
            min_separation_m=np.array([st.min_separation_m for st in s]),
            close_pairs=counts[:, 0],
            outside_geofence=counts[:, 1],
            tracking=np.array(tracking, dtype=bool),
            paths_m=tuple(self._paths),
            phases_completed=tuple(self._completed),
            safety_distance_m=self.safety_distance_m,
            zone=self.zone,
        )


def summarize(record: MissionRecord, **extra: Any) -> dict[str, Any]:
    """The report figures of one mission, plus ``extra`` entries."""
    error = record.tracking_error_m[record.tracking]
    min_sep = float(np.min(record.min_separation_m))
    return {
        "drones": record.n_drones,
        "duration_s": round(float(record.time_s[-1] - record.time_s[0]), 3),
        "min_separation_m": _finite_or_none(min_sep),
        "safety_distance_m": record.safety_distance_m,
        "separation_violations": int(record.close_pairs.sum()),
        "geofence_violations": int(record.outside_geofence.sum()),
        "mean_tracking_error_m": _finite_or_none(float(np.mean(error)) if error.size else math.nan),
        "max_tracking_error_m": _finite_or_none(float(np.max(error)) if error.size else math.nan),
        "rms_tracking_error_m": _finite_or_none(
            float(np.sqrt(np.mean(error**2))) if error.size else math.nan
        ),
        "phases_completed": list(record.phases_completed),
        "zone_size_m": [record.zone.size_x_m, record.zone.size_y_m, record.zone.size_z_m],
        **extra,
    }


def write_report(path: str | Path, report: dict[str, Any]) -> Path:
    """Write ``report`` as indented JSON (creating the folder); returns the path."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    return out


def _finite_or_none(value: float) -> float | None:
    return round(value, 4) if math.isfinite(value) else None
