"""COLREG compliance of a run, per obstacle and per rule.

The evaluation follows the protocol-based approach of Woerner et al. (2019, "Quantifying
protocol evaluation for autonomous collision avoidance", Autonomous Robots 43) and Minne (2017,
"Automatic testing of maritime collision avoidance methods with sensor fusion", MSc thesis,
NTNU): the encounter is classified once, at the first step with a collision risk (eq. (5) of the
paper on the present velocities, with ``evaluation.t_max`` and ``evaluation.d_min``), and the
own ship's track from then until the closest approach to that obstacle is scored against what
the rules ask of its role.  Every score lies in ``[0, 1]``; the thresholds are parameters.

Terms (own heading ``psi``, speed over ground ``U``, both relative to their values at the first
risk; the window is from the first risk to the closest approach):

* *action*: the first step in the window at which the heading has changed by at least
  ``action_course_deg`` or the speed by at least ``action_speed_ratio``;
* *early* (rules 8(a), 16): 1 if the TCPA at the action is at least ``early_tcpa`` s, 0 if it is
  ``late_tcpa`` s or less or there is no action, linear between;
* *readily apparent* (rule 8(b)): the largest heading change over ``apparent_course_deg``, or the
  largest speed reduction over ``apparent_speed_ratio``, whichever is closer to 1 (capped at 1);
* *safe distance* (rule 8(d)): 1 if the closest distance to the obstacle is at least ``d_min``,
  else the ratio;
* *to starboard* (rules 14, 15): 1 if the heading turned to starboard by at least the action
  threshold and never to port by more than ``port_tolerance_deg`` at a step where the collision
  risk with the obstacle exists (a turn back towards the path once the risk is over is not an
  alteration to port), else 0;
* *port to port* (rule 14): the obstacle is on the own port side at the closest approach;
* *not ahead* (rule 15): the own ship does not cross the obstacle's track line ahead of it
  within ``crossing_range`` m;
* *kept course and speed* (rule 17(a)(i)): from the first risk until the stand-on vessel may act
  (the obstacle's DCPA is below ``d_min`` and its TCPA within ``stand_on_tcpa`` s or its range
  within ``stand_on_range`` m; the defaults of usvlab's stand-on trigger), or until it has a
  give-way duty towards another vessel at risk (it cannot stand on and give way at once, rule
  2(b)), the heading stays within
  ``stand_on_course_deg`` and the speed within ``stand_on_speed_ratio``; beyond those a score
  falling linearly to 0 at the readily-apparent thresholds;
* *no port turn* (rule 17(c)): once it may act, a stand-on vessel with the obstacle on its port
  side (forward of the stern sector, relative bearing above 247.5 deg) does not turn to port by
  more than ``port_tolerance_deg`` while the risk exists.

Rules scored per own role: give-way in a head-on encounter: rule 8 (mean of readily apparent and
safe distance), rule 14 (mean of to starboard and port to port), rule 16 (mean of early and
readily apparent); give-way when crossing: rules 8, 15 (mean of not ahead and to starboard), 16;
overtaking: rules 8, 13 (safe distance), 16; stand-on and overtaken: rule 17 (the lower of kept
course and speed and no port turn).  An obstacle's score is the mean of its rules; the run's
``colreg_score`` the mean over the obstacles that posed a risk, ``colreg_rule<N>`` the mean of
rule N over the obstacles it applied to (``None`` where none did).

A run that collides (hulls touching, as ``collided`` of the core metrics) keeps no rule: its
``colreg_score`` is 0, every rule column that applied is 0 (every one, if no risk was ever
seen), each obstacle's scores in ``colregs`` are 0, and ``colreg_void`` says why ("collision
with T1 at 42.3 s: every rule scored 0"); it is ``None`` for a run without a collision.

Limits: the heading is the vessel's own (not the route's): a waypoint turn inside a window
counts as an alteration, so score encounters on straight legs (as the generated suites are).
"""

from __future__ import annotations

import json
import math
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from pydantic import Field

from usvlab import ComponentParams
from usvlab.contract.extensions import Metric, MetricValue, RunRecord

if TYPE_CHECKING:  # pragma: no cover
    from usvlab.contract.trajectory import EncounterGeometry

#: Relative bearings from this to 360 minus this are abaft the beam (usvlab's classification).
STERN_SECTOR_DEG = 112.5
RULES = ("rule8", "rule13", "rule14", "rule15", "rule16", "rule17")


def _ramp(x: float, zero_at: float, one_at: float) -> float:
    """0 at ``zero_at``, 1 at ``one_at``, linear between, clipped."""
    if one_at == zero_at:
        return float(x >= one_at)
    return float(min(1.0, max(0.0, (x - zero_at) / (one_at - zero_at))))


def _wrap_deg(a: np.ndarray) -> np.ndarray:
    return (a + 180.0) % 360.0 - 180.0


def _first_collision(run: RunRecord) -> tuple[str, float] | None:
    """The obstacle the own ship first collided with (hulls touching, as in the core metrics) and when."""
    from usvlab.contract.trajectory import obstacle_column

    t = run.trajectory["t"].to_numpy()
    first: tuple[str, float] | None = None
    for o in run.scenario.obstacles:
        dist = run.trajectory[obstacle_column(o.name, "distance")].to_numpy()
        touching = dist < 0.5 * (run.scenario.own_ship.length + o.length)
        if touching.any():
            k = int(np.argmax(touching))
            if first is None or t[k] < first[1]:
                first = (o.name, float(t[k]))
    return first


class ColregCompliance(Metric):
    """Per obstacle: encounter, role, action, passing side and a score per COLREG rule (8, 13-17)."""

    kind = "colregs"
    columns: ClassVar[dict[str, str]] = {
        "encounter": "encounter types at first risk, '+'-joined and sorted ('none' without a risk)",
        "colreg_score": "mean over the obstacles with a risk of their mean rule score, 0-1",
        **{f"colreg_{r}": f"mean score of COLREG {r.replace('rule', 'rule ')} over the obstacles it applies to" for r in RULES},
        "give_way_starboard": "every give-way action (head-on, crossing) was to starboard",
        "stand_on_kept": "every stand-on vessel role kept course and speed while it should",
        "colregs": "per obstacle: type, role, action time/range/TCPA, turns, passing side, scores (JSON)",
        "colreg_void": "why every score is 0 (a collision), None otherwise",
    }
    column_types: ClassVar[dict[str, str]] = {
        "colreg_void": "text",
        "encounter": "text",
        "give_way_starboard": "bool",
        "stand_on_kept": "bool",
        "colregs": "json",
    }

    class Params(ComponentParams):
        action_course_deg: float = Field(5.0, gt=0, description="a heading change this large is an action, deg")
        action_speed_ratio: float = Field(0.1, gt=0, lt=1, description="a relative speed change this large is an action")
        early_tcpa: float = Field(30.0, gt=0, description="an action with at least this TCPA is early, s")
        late_tcpa: float = Field(10.0, ge=0, description="an action with this TCPA or less is not early, s")
        apparent_course_deg: float = Field(30.0, gt=0, description="a heading change that is readily apparent (rule 8), deg")
        apparent_speed_ratio: float = Field(0.5, gt=0, le=1, description="a speed reduction that is readily apparent")
        port_tolerance_deg: float = Field(5.0, ge=0, description="a turn to port up to this is not a port turn, deg")
        stand_on_course_deg: float = Field(5.0, ge=0, description="a stand-on vessel keeps its heading within this, deg")
        stand_on_speed_ratio: float = Field(0.1, ge=0, lt=1, description="... and its speed within this ratio")
        stand_on_tcpa: float = Field(25.0, gt=0, description="the stand-on vessel may act once TCPA is this near, s")
        stand_on_range: float = Field(80.0, gt=0, description="... or the range this near (with DCPA < d_min), m")
        crossing_range: float = Field(300.0, gt=0, description="crossing the target's track ahead within this range counts, m")

    params: Params

    def compute(self, run: RunRecord) -> dict[str, MetricValue]:
        from usvlab.contract.trajectory import encounter_geometry, obstacle_column

        seen = [o.name for o in run.scenario.obstacles if not run.trajectory[obstacle_column(o.name, "x")].isna().all()]
        geo = {name: encounter_geometry(run.scenario, run.trajectory, name) for name in seen}  # recorded vessels: those seen
        per = {}
        for n, g in geo.items():
            duty = np.zeros(len(run.trajectory), dtype=bool)  # a give-way duty towards another vessel at risk
            for m, other in geo.items():
                if m != n and other.role in ("give_way", "overtaking"):
                    duty |= other.risk
            per[n] = self.evaluate(run, n, duty, g)
        risky = {n: e for n, e in per.items() if e["risk"]}
        out: dict[str, MetricValue] = {
            "encounter": "+".join(sorted(e["type"] for e in risky.values())) or "none",
            "colreg_score": float(np.mean([e["score"] for e in risky.values()])) if risky else None,
        }
        for r in RULES:
            vals = [e["scores"][r] for e in risky.values() if r in e["scores"]]
            out[f"colreg_{r}"] = float(np.mean(vals)) if vals else None
        gw = [e["to_starboard"] for e in risky.values() if e["type"] in ("head_on", "crossing_give_way")]
        so = [e["kept_course_and_speed"] for e in risky.values() if e["role"] in ("stand_on", "overtaken")]
        out["give_way_starboard"] = bool(all(x == 1.0 for x in gw)) if gw else None
        out["stand_on_kept"] = bool(all(x == 1.0 for x in so)) if so else None
        out["colreg_void"] = None
        hit = _first_collision(run)
        if hit is not None:  # no rule is kept by a vessel that collides: every score is 0 and says why
            name, t_hit = hit
            out["colreg_void"] = f"collision with {name} at {t_hit:.1f} s: every rule scored 0"
            out["colreg_score"] = 0.0
            for r in RULES:  # the rules that applied (all of them if no risk was ever seen)
                if out[f"colreg_{r}"] is not None or not risky:
                    out[f"colreg_{r}"] = 0.0
            for e in per.values():
                e["void"] = out["colreg_void"]
                if "scores" in e:
                    e["scores"] = dict.fromkeys(e["scores"], 0.0)
                    e["score"] = 0.0
        out["colregs"] = json.loads(json.dumps(per))  # plain JSON types
        return out

    def evaluate(
        self, run: RunRecord, name: str, duty_elsewhere: np.ndarray | None = None, geometry: EncounterGeometry | None = None
    ) -> dict[str, Any]:
        """The evaluation of one obstacle (see the module docstring).

        ``duty_elsewhere`` marks the steps at which the own ship has a give-way duty towards
        another vessel at risk: a stand-on role's hold ends there (rule 2(b): it cannot keep
        course and speed and give way at once).  ``geometry`` is the obstacle's
        :class:`usvlab.contract.trajectory.EncounterGeometry` if the caller has it already.
        """
        # long: one obstacle's scores, term after term as the module docstring lists them
        from usvlab.contract.trajectory import encounter_geometry

        p = self.params
        g = geometry if geometry is not None else encounter_geometry(run.scenario, run.trajectory, name)
        ev = run.scenario.evaluation
        t, eta, v_a, p_b, chi_b, dist = g.t, g.eta, g.v_own, g.p_b, g.course_b, g.distance
        tcpa, dcpa, risk, k0, kind, role = g.tcpa, g.dcpa, g.risk, g.k0, g.kind, g.role
        entry: dict[str, Any] = {"type": kind, "role": role, "risk": bool(risk.any()), "at": float(t[k0])}
        if not risk.any():
            return entry
        k_cpa = k0 + int(np.nanargmin(dist[k0:]))  # NaN while a recorded vessel is absent
        w = slice(k0, k_cpa + 1)
        speed = np.hypot(v_a[:, 0], v_a[:, 1])
        u0 = max(float(speed[k0]), 1e-9)
        dpsi = _wrap_deg(np.degrees(eta[w, 2] - eta[k0, 2]))
        dspeed = (speed[w] - u0) / u0
        acted = (np.abs(dpsi) >= p.action_course_deg) | (np.abs(dspeed) >= p.action_speed_ratio)
        ka = k0 + int(np.argmax(acted)) if acted.any() else None
        # a turn back to port once the risk is over (the return to the path) is not a port alteration
        at_risk = risk[w]
        starboard = float(max(dpsi.max(), 0.0))
        port = float(max(-dpsi[at_risk].min(), 0.0)) if at_risk.any() else 0.0
        slow_down = float(max(-dspeed.min(), 0.0))
        bearing = math.degrees(float(np.mod(np.arctan2(*(p_b[k_cpa] - eta[k_cpa, :2])[::-1]) - eta[k_cpa, 2], 2 * math.pi)))
        entry |= {
            "cpa_time": float(t[k_cpa]),
            "cpa_distance": float(dist[k_cpa]),
            "passing_side": "starboard" if 0.0 < bearing < 180.0 else "port",
            "max_starboard_deg": starboard,
            "max_port_deg": port,
            "max_speed_reduction": slow_down,
            "action_time": None if ka is None else float(t[ka]),
            "action_range": None if ka is None else float(dist[ka]),
            "action_tcpa": None if ka is None else float(tcpa[ka]),
        }
        safe = min(1.0, float(dist[k_cpa]) / ev.d_min)
        apparent = max(
            min(1.0, float(np.abs(dpsi).max()) / p.apparent_course_deg),
            min(1.0, slow_down / p.apparent_speed_ratio),
        )
        early = 0.0 if ka is None else _ramp(float(tcpa[ka]), p.late_tcpa, p.early_tcpa)
        to_starboard = float(starboard >= p.action_course_deg and port <= p.port_tolerance_deg)
        scores: dict[str, float] = {}
        if role in ("give_way", "overtaking"):
            scores["rule8"] = (apparent + safe) / 2
            scores["rule16"] = (early + apparent) / 2
            entry |= {"early": early, "readily_apparent": apparent, "safe_distance": safe}
            if kind == "head_on":
                port_to_port = float(entry["passing_side"] == "port")
                scores["rule14"] = (to_starboard + port_to_port) / 2
                entry |= {"to_starboard": to_starboard, "port_to_port": port_to_port}
            elif kind == "crossing_give_way":
                ahead = self._crossed_ahead(eta[k0:, :2], p_b[k0:], chi_b[k0:], dist[k0:])
                scores["rule15"] = ((not ahead) + to_starboard) / 2
                entry |= {"to_starboard": to_starboard, "crossed_ahead": ahead}
            else:
                scores["rule13"] = safe
        else:
            may_act = (dcpa < ev.d_min) & (((tcpa >= 0) & (tcpa <= p.stand_on_tcpa)) | (dist <= p.stand_on_range))
            may_act[:k0] = False
            k_act = int(np.argmax(may_act)) if may_act.any() else k_cpa + 1
            duty = np.zeros(len(t), dtype=bool) if duty_elsewhere is None else duty_elsewhere.copy()
            duty[:k0] = False
            k_duty = int(np.argmax(duty)) if duty.any() else k_cpa + 1
            hold = slice(0, max(0, min(k_act, k_duty, k_cpa + 1) - k0))
            dev_c = float(np.abs(dpsi[hold]).max()) if len(dpsi[hold]) else 0.0
            dev_s = float(np.abs(dspeed[hold]).max()) if len(dspeed[hold]) else 0.0
            keep = min(
                1.0 if dev_c <= p.stand_on_course_deg else _ramp(-dev_c, -p.apparent_course_deg, -p.stand_on_course_deg),
                1.0 if dev_s <= p.stand_on_speed_ratio else _ramp(-dev_s, -p.apparent_speed_ratio, -p.stand_on_speed_ratio),
            )
            no_port = 1.0
            if k_act <= k_cpa:
                side = math.degrees(float(np.mod(np.arctan2(*(p_b[k_act] - eta[k_act, :2])[::-1]) - eta[k_act, 2], 2 * math.pi)))
                after = _wrap_deg(np.degrees(eta[k_act : k_cpa + 1, 2] - eta[k_act, 2]))[risk[k_act : k_cpa + 1]]
                if side > 360.0 - STERN_SECTOR_DEG and len(after) and after.min() < -p.port_tolerance_deg:
                    no_port = 0.0
            scores["rule17"] = min(keep, no_port)
            entry |= {
                "kept_course_and_speed": keep,
                "no_port_turn": no_port,
                "may_act_at": None if k_act > k_cpa else float(t[k_act]),
                "give_way_elsewhere_at": None if k_duty > k_cpa else float(t[k_duty]),
                "hold_heading_change_deg": dev_c,
                "hold_speed_change": dev_s,
            }
        entry["scores"] = scores
        entry["score"] = float(np.mean(list(scores.values())))
        return entry

    def _crossed_ahead(self, p_a: np.ndarray, p_b: np.ndarray, chi_b: np.ndarray, dist: np.ndarray) -> bool:
        """The own ship crossed the target's track line ahead of it, within ``crossing_range``."""
        rel = p_a - p_b
        c, s = np.cos(chi_b), np.sin(chi_b)
        along, across = rel[:, 0] * c + rel[:, 1] * s, -rel[:, 0] * s + rel[:, 1] * c
        seen = np.isfinite(across[1:]) & np.isfinite(across[:-1])  # a recorded vessel's absence is no crossing
        flips = np.nonzero((np.signbit(across[1:]) != np.signbit(across[:-1])) & seen)[0]
        return bool(any(along[i] > 0.0 and dist[i] <= self.params.crossing_range for i in flips))
