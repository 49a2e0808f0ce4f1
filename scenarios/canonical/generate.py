"""Write the canonical encounter suite: ``python scenarios/canonical/generate.py``.

The own ship (the paper's USV, 8 m) starts at the origin heading north at 5 m/s on a straight
route to (600, 0). Every target would meet the own ship's nominal position (250, 0) at t = 50 s
if nobody manoeuvred: a collision course by construction, with the targets of a combination all
converging on the same point. Targets start 250 m from that point at 5 m/s (closer when slower).
The safe distance is the paper's ``d_min = 20 m`` (:data:`D_MIN`), stated once at the top level.

Each encounter is named by its parts; each part is an encounter type from the own ship's view
and the target's course (deg, clockwise from north) and speed (m/s):

* ``head_on``: target on the reciprocal course; own role give-way (rule 14), pass port to port;
* ``give_way_<course>``: target crossing from starboard; own role give-way (rule 15), keep out of
  its way, do not cross ahead of it, alter to starboard;
* ``stand_on_<course>``: target crossing from port; own role stand-on (rule 17): keep course and
  speed until the give-way vessel evidently does not act, then do not alter to port;
* ``overtaking``: target ahead on the same course at half the speed; own role overtaking
  (rule 13): keep out of its way until past and clear;
* ``overtaking_<pct>pct``: the same at ``pct`` % of the own speed (35, 70 or 75): a slower vessel
  on the own route that keeps sailing along it, through the goal and beyond; the own ship must
  get past it and back to the route ahead of it (or behind it, if it cannot get ahead) and reach
  the goal;
* ``overtaken``: target astern on the same course at 1.5 times the speed; own role stand-on.

A part may meet the own ship's nominal position at another time than t = 50 s (:data:`MEET_TIME`,
suffix ``_late``: t = 90 s, 200 m further along the route), so that two vessels on the route (a
second slower vessel, a vessel meeting head-on) are not at the same point at the same time.

The files are generated, not edited: change this script and run it again.
"""

from __future__ import annotations

import math
from pathlib import Path

import yaml

HERE = Path(__file__).resolve().parent
MEET, T_MEET, OWN_SPEED = (250.0, 0.0), 50.0, 5.0
#: The safe distance d_min (m, Table 2), stated once: the policy and the evaluation take it.
D_MIN = 20.0

#: part -> (target course deg, speed m/s, encounter type, own role, what COLREGs ask of the own ship)
PARTS: dict[str, tuple[float, float, str, str, str]] = {
    "head_on": (180.0, 5.0, "head_on", "give_way", "alter to starboard, pass port to port"),
    "give_way_225": (225.0, 5.0, "crossing_give_way", "give_way", "keep out of the way, pass astern, alter to starboard"),
    "give_way_270": (270.0, 5.0, "crossing_give_way", "give_way", "keep out of the way, pass astern, alter to starboard"),
    "give_way_315": (315.0, 5.0, "crossing_give_way", "give_way", "keep out of the way, pass astern, alter to starboard"),
    "stand_on_045": (45.0, 5.0, "crossing_stand_on", "stand_on", "keep course and speed, then do not alter to port"),
    "stand_on_090": (90.0, 5.0, "crossing_stand_on", "stand_on", "keep course and speed, then do not alter to port"),
    "stand_on_135": (135.0, 5.0, "crossing_stand_on", "stand_on", "keep course and speed, then do not alter to port"),
    "overtaking": (0.0, 2.5, "overtaking", "overtaking", "keep out of the way until past and clear"),
    "overtaken": (0.0, 7.5, "overtaken", "stand_on", "keep course and speed, then act as stand-on vessel"),
}
#: The slower vessels on the own route (rule 13), at 35, 70 and 75 % of the own speed.
for _pct in (35, 70, 75):
    PARTS[f"overtaking_{_pct}pct"] = (
        0.0,
        OWN_SPEED * _pct / 100.0,
        "overtaking",
        "overtaking",
        "keep out of the way until past and clear, back to the route ahead of it, reach the goal",
    )
#: Parts that meet the own ship's nominal position later than T_MEET (s): the part's name with ``_late``.
MEET_TIME: dict[str, float] = {"_late": 90.0}

SUITE: list[tuple[str, ...]] = [
    # one target
    ("head_on",),
    ("give_way_225",),
    ("give_way_270",),
    ("give_way_315",),
    ("stand_on_045",),
    ("stand_on_090",),
    ("stand_on_135",),
    ("overtaking",),
    ("overtaken",),
    # two targets
    ("head_on", "give_way_270"),
    ("head_on", "stand_on_090"),
    ("give_way_270", "stand_on_090"),
    ("give_way_225", "give_way_315"),
    ("overtaking", "head_on"),
    ("overtaking", "give_way_270"),
    ("stand_on_045", "give_way_315"),
    # three targets
    ("head_on", "give_way_270", "stand_on_090"),
    ("head_on", "give_way_225", "give_way_315"),
    ("overtaking", "give_way_270", "stand_on_090"),
    ("head_on", "stand_on_045", "stand_on_135"),
    ("give_way_225", "give_way_270", "give_way_315"),
    ("overtaking", "head_on", "give_way_270"),
    # a slower vessel on the route to the goal and beyond (rule 13, then back to the route ahead of it)
    ("overtaking_35pct",),
    ("overtaking_70pct",),
    ("overtaking_75pct",),
    ("overtaking_70pct", "give_way_270"),
    ("overtaking_70pct", "give_way_315"),
    ("overtaking_70pct", "stand_on_090"),
    ("overtaking_70pct", "head_on_late"),
    ("overtaking_75pct", "overtaking_35pct_late"),
]


def kind_of(part: str) -> tuple[str, float]:
    """The part's entry in :data:`PARTS` and the time (s) it meets the own ship's nominal position."""
    for suffix, t_meet in MEET_TIME.items():
        if part.endswith(suffix):
            return part[: -len(suffix)], t_meet
    return part, T_MEET


def target(part: str, index: int) -> dict[str, object]:
    """Obstacle mapping of ``part`` on a collision course with the nominal own ship."""
    kind, t_meet = kind_of(part)
    course, speed, *_ = PARTS[kind]
    c = math.radians(course)
    meet = (OWN_SPEED * t_meet, 0.0)
    start = (meet[0] - t_meet * speed * math.cos(c), meet[1] - t_meet * speed * math.sin(c))
    return {"name": f"T{index + 1}", "position": [round(start[0], 6), round(start[1], 6)], "heading_deg": course, "speed": speed}


def scenario(parts: tuple[str, ...]) -> tuple[str, dict[str, object], str]:
    """(file name, scenario mapping, header comment) of one encounter."""
    name = "__".join(parts)
    lines = [
        f"Canonical encounter '{name}' (generated by scenarios/canonical/generate.py; do not edit).",
        "Own ship: origin, heading north, 5 m/s, route to (600, 0); every target would meet its nominal",
        "position (250, 0) at t = 50 s. Targets:",
    ]
    for i, part in enumerate(parts):
        base, t_meet = kind_of(part)
        course, speed, kind, role, duty = PARTS[base]
        when = "" if t_meet == T_MEET else f", meeting the nominal own ship at t = {t_meet:g} s"
        lines.append(f"  T{i + 1}: {kind}, course {course:g} deg, {speed:g} m/s{when}; own role {role}: {duty}.")
    data = {
        "name": name,
        "description": "; ".join(
            f"T{i + 1} {PARTS[kind_of(p)[0]][2]} (own role {PARTS[kind_of(p)[0]][3]})" for i, p in enumerate(parts)
        ),
        "duration": 200.0,
        "dt": 0.1,
        "d_min": D_MIN,
        "own_ship": {"position": [0.0, 0.0], "heading": 0.0, "speed": OWN_SPEED, "waypoints": [[0.0, 0.0], [600.0, 0.0]]},
        "obstacles": [target(p, i) for i, p in enumerate(parts)],
        "components": {"avoidance": {"kind": "pvo"}},
        "evaluation": {"snapshot_times": [0.0, 30.0, 45.0, 60.0, 90.0]},
    }
    return f"{name}.yaml", data, "\n".join(f"# {line}" for line in lines) + "\n"


def main() -> None:
    for old in HERE.glob("*.yaml"):
        old.unlink()
    for parts in SUITE:
        fname, data, header = scenario(parts)
        (HERE / fname).write_text(header + yaml.safe_dump(data, sort_keys=False, default_flow_style=None))
    print(f"wrote {len(SUITE)} scenarios to {HERE}")


if __name__ == "__main__":
    main()
