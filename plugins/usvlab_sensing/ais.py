"""The sensor ``ais``: position reports of the Automatic Identification System, labelled by the vessel's name.

Each vessel's transponder reports at the intervals of Recommendation ITU-R M.1371-5 (2014), Annex 1,
Table 1 (class A, by speed over ground and whether the vessel is changing course) or Table 2
(class B "CS"), from the vessel's true state at the report's time, with Gaussian noise on the
position, the speed over ground (SOG) and the course over ground (COG); a report is lost with a
probability (``dropout``) and reaches the own ship ``latency`` seconds after its time of validity.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import ClassVar, Literal

import numpy as np
from pydantic import Field

from usvlab.contract.components import Array, ComponentParams, Obstacles
from usvlab.contract.kinematics import wrap_angle
from usvlab.contract.sensing import Measurements, Sensor

#: One knot in m/s.
KNOT = 1852.0 / 3600.0

#: Reporting intervals (s) of ITU-R M.1371-5, Annex 1: ``(upper SOG bound in knots, interval, interval while changing
#: course)``, the first band whose bound the SOG does not exceed.  Class A: Table 1 (a ship under way; the 3 min
#: of a ship at anchor or moored is left out, every vessel here is under way); class B "CS": Table 2.
REPORTING_INTERVALS: dict[str, tuple[tuple[float, float, float], ...]] = {
    "A": ((14.0, 10.0, 10.0 / 3.0), (23.0, 6.0, 2.0), (math.inf, 2.0, 2.0)),
    "B": ((2.0, 180.0, 180.0), (math.inf, 30.0, 30.0)),
}


def report_interval(ais_class: str, sog: float, changing_course: bool) -> float:
    """The reporting interval (s) of a class ``"A"`` or ``"B"`` transponder at ``sog`` (m/s), changing course or not."""
    knots = sog / KNOT
    for bound, steady, turning in REPORTING_INTERVALS[ais_class]:
        if knots <= bound:
            return turning if changing_course else steady
    raise ValueError(f"no reporting interval for SOG {sog!r}")  # pragma: no cover - the last bound is infinite


class AIS(Sensor):
    """AIS position reports at the ITU-R M.1371 intervals, with noise, latency and dropouts (labelled by name)."""

    kind: ClassVar[str] = "ais"
    gives_states: ClassVar[bool] = True

    class Params(ComponentParams):
        ais_class: Literal["A", "B"] = Field(
            "A", description="transponder class of every vessel: 'A' (ITU-R M.1371 Table 1) or 'B' (class B CS, Table 2)"
        )
        position_std: float = Field(5.0, ge=0.0, description="noise of the reported position, m (per axis, GNSS)")
        sog_std: float = Field(0.1, ge=0.0, description="noise of the reported speed over ground, m/s")
        cog_std_deg: float = Field(1.0, ge=0.0, description="noise of the reported course over ground, deg")
        latency: float = Field(1.0, ge=0.0, description="time from a report's validity to its reception, s")
        dropout: float = Field(0.05, ge=0.0, lt=1.0, description="probability that a report is lost, 0 to 1")
        turn_threshold_deg: float = Field(
            1.0,
            gt=0.0,
            description="a vessel whose course over ground changes faster than this (deg/s) is 'changing course' "
            "(a usvlab choice: M.1371 does not define it by a rate)",
        )
        random_phase: bool = Field(
            True, description="each transponder's first report at a random instant within its first interval (else at t = 0)"
        )

    params: Params

    def reset(self, names: Sequence[str], rng: np.random.Generator, dt: float) -> None:
        """No report sent yet; the first report times drawn (``random_phase``)."""
        self._names, self._rng, self._dt = tuple(names), rng, float(dt)
        self._next: Array | None = None  # the next report time per vessel (s)
        self._course: Array | None = None  # the courses at the previous sample (rad)
        self._queue: list[tuple[float, int, tuple[float, ...]]] = []  # (arrival, vessel, report) in the air

    def _intervals(self, sog: Array, rate: Array) -> Array:
        turning = np.abs(rate) > math.radians(self.params.turn_threshold_deg)
        return np.array([report_interval(self.params.ais_class, float(s), bool(c)) for s, c in zip(sog, turning)])

    def _slots(self, truth: Obstacles) -> np.ndarray:
        """The index in the scenario's vessels of each vessel of ``truth`` (all of them, or those present)."""
        if len(truth) == len(self._names):
            return np.arange(len(self._names))
        index = {name: j for j, name in enumerate(self._names)}
        return np.array([index[name] for name in truth.names], dtype=np.intp)

    def measure(self, t: float, own_eta: Array, own_nu: Array, truth: Obstacles) -> Measurements:
        """The reports received at ``t``: of the vessels present (a recorded vessel that appears gets its first report
        time drawn then; one that is absent sends nothing)."""
        p, rng, eps = self.params, self._rng, 1e-9
        m = len(self._names)
        if self._next is None:
            self._next, self._course = np.full(m, np.nan), np.full(m, np.nan)
        assert self._course is not None
        slots = self._slots(truth)
        sog, cog = truth.speed, truth.course
        previous = self._course[slots]
        rate = np.where(np.isnan(previous), 0.0, wrap_angle(cog - np.nan_to_num(previous)) / self._dt)
        self._course[:] = np.nan
        self._course[slots] = cog
        new = np.flatnonzero(np.isnan(self._next[slots]))
        if len(new):  # seen for the first time: the first report within the first interval
            first = self._intervals(sog[new], rate[new])
            self._next[slots[new]] = t + (rng.uniform(0.0, first) if p.random_phase else np.zeros(len(new)))
        due = np.flatnonzero(self._next[slots] <= t + eps)
        if len(due):
            self._next[slots[due]] = t + self._intervals(sog[due], rate[due])
        sigma_c = math.radians(p.cog_std_deg)
        for i in due.tolist():
            noise = rng.normal(0.0, 1.0, 4)
            lost = rng.random() < p.dropout
            if lost:
                continue
            n, e = truth.position[i] + p.position_std * noise[:2]
            s = max(0.0, float(sog[i]) + p.sog_std * noise[2])
            c = float(cog[i]) + sigma_c * noise[3]
            self._queue.append((t + p.latency, int(slots[i]), (t, n, e, s, c, float(truth.length[i]))))
        arrived = [q for q in self._queue if q[0] <= t + eps]
        if not arrived:
            return Measurements.empty(t)
        self._queue = [q for q in self._queue if q[0] > t + eps]
        return self._reports(t, arrived, sigma_c)

    def _reports(self, t: float, arrived: list[tuple[float, int, tuple[float, ...]]], sigma_c: float) -> Measurements:
        p = self.params
        k = len(arrived)
        valid, pos, vel, length = np.empty(k), np.empty((k, 2)), np.empty((k, 2)), np.empty(k)
        vcov = np.empty((k, 2, 2))
        for j, (_, _, (tv, n, e, s, c, ln)) in enumerate(arrived):
            cc, sc = math.cos(c), math.sin(c)
            valid[j], pos[j], vel[j], length[j] = tv, (n, e), (s * cc, s * sc), ln
            jac = np.array([[cc, -s * sc], [sc, s * cc]])  # d(v_north, v_east) / d(SOG, COG)
            vcov[j] = jac @ np.diag([p.sog_std**2, sigma_c**2]) @ jac.T
        pcov = np.broadcast_to(p.position_std**2 * np.eye(2), (k, 2, 2)).copy()
        labels = tuple(self._names[i] for _, i, _ in arrived)
        return Measurements(float(t), labels, valid, pos, pcov, vel, vcov, length, scanned=False)
