"""Scenario generators: the geometry of the COLREG encounter generator, reproducibility, suites."""

from __future__ import annotations

import math
import subprocess

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from usvlab.contract.colregs import Encounter, classify
from usvlab.contract.cpa import cpa
from usvlab.contract.errors import ConfigError, UsvlabError
from usvlab.contract.kinematics import course_velocity, relative_bearing
from usvlab.study.suite import bound_generator, expand
from usvlab_generators import DEFAULT_RANGES, ENCOUNTER_TYPES, in_bearing_range, target_start


@given(
    psi=st.floats(-math.pi, math.pi),
    course_rel=st.floats(-math.pi, math.pi),
    ratio=st.floats(0.1, 3.0),
    tcpa=st.floats(1.0, 200.0),
    dcpa=st.floats(-50.0, 50.0),
)
def test_target_start_meets_the_own_ship_as_stated(psi, course_rel, ratio, tcpa, dcpa):
    """If nobody manoeuvres, the target's closest approach comes after tcpa seconds at |dcpa| metres."""
    speed_a = 4.0
    v_a = course_velocity(speed_a, psi)
    v_b = course_velocity(ratio * speed_a, psi + course_rel)
    if np.hypot(*(v_b - v_a)) < 0.2:  # no relative motion: the closest approach is not defined
        return
    p_a = np.array([10.0, -20.0])
    pos, course, speed = target_start(p_a, psi, speed_a, course_rel, ratio, tcpa, dcpa)
    assert speed == pytest.approx(ratio * speed_a)
    t, d = cpa(p_a[None, :], v_a[None, :], pos[None, :], course_velocity(speed, course)[None, :])
    assert float(t[0]) == pytest.approx(tcpa, rel=1e-6, abs=1e-6)
    assert float(d[0]) == pytest.approx(abs(dcpa), rel=1e-6, abs=1e-6)


@given(seed=st.integers(0, 10_000), kind=st.sampled_from(ENCOUNTER_TYPES))
def test_each_generated_target_is_of_its_stated_type_and_ranges(shared_registry, seed, kind):
    gen = bound_generator(shared_registry, "colreg", {"types": [kind], "tcpa": [40, 70], "dcpa": [0, 10]})
    (sc,) = gen.generate(1, seed, shared_registry)
    own, (tgt,) = sc.own_ship, sc.obstacles
    p_a = np.asarray(own.position)
    v_a = course_velocity(own.speed, own.heading)
    v_b = course_velocity(tgt.speed, tgt.heading)
    code = classify(p_a, own.heading, v_a, np.asarray(tgt.position)[None, :], np.array([tgt.heading]), v_b[None, :])[0]
    assert Encounter(int(code)).label == kind
    t, d = cpa(p_a[None, :], v_a[None, :], np.asarray(tgt.position)[None, :], v_b[None, :])
    assert 40.0 - 1e-6 <= float(t[0]) <= 70.0 + 1e-6
    assert float(d[0]) <= 10.0 + 1e-6
    r = DEFAULT_RANGES[kind]
    assert in_bearing_range(math.degrees(float(relative_bearing(p_a, own.heading, tgt.position))), r["bearing_deg"])
    course_rel = (math.degrees(tgt.heading - own.heading) - r["course_relative_deg"][0]) % 360.0
    assert course_rel <= (r["course_relative_deg"][1] - r["course_relative_deg"][0]) + 1e-6
    assert tgt.speed / own.speed == pytest.approx(np.clip(tgt.speed / own.speed, *r["speed_ratio"]))
    assert sc.name.endswith(kind) and kind in sc.description


def test_bearing_ranges_wrap_through_north():
    assert in_bearing_range(355.0, (350.0, 10.0)) and in_bearing_range(5.0, (350.0, 10.0))
    assert not in_bearing_range(180.0, (350.0, 10.0))
    assert in_bearing_range(90.0, (10.0, 110.0)) and not in_bearing_range(200.0, (10.0, 110.0))


def test_multi_target_mixes_and_determinism(shared_registry):
    gen = bound_generator(shared_registry, "colreg", {"targets": [2, 3]})
    a, b = gen.generate(6, 11, shared_registry), gen.generate(6, 11, shared_registry)
    assert [s.model_dump() for s in a] == [s.model_dump() for s in b]
    assert all(2 <= len(s.obstacles) <= 3 for s in a)
    # scenario i does not depend on how many are drawn
    assert gen.generate(2, 11, shared_registry)[1].model_dump() == a[1].model_dump()
    assert gen.generate(6, 12, shared_registry)[0].model_dump() != a[0].model_dump()


def test_bad_generator_parameters_name_the_field(shared_registry):
    from usvlab.study.suite import generated

    with pytest.raises(ConfigError, match="types"):
        generated("colreg", 2, 0, {"types": ["head_in"]}, shared_registry)
    with pytest.raises(ConfigError, match="ranges"):
        generated("colreg", 2, 0, {"ranges": {"headon": {}}}, shared_registry)
    with pytest.raises(UsvlabError, match="colreg"):
        generated("colregs", 2, 0, {}, shared_registry)  # unknown kind: close matches suggested


def test_random_encounters_generator_is_the_monte_carlo_sampler(shared_registry):
    from usvlab.study.montecarlo import MonteCarloSpec, samples

    gen = bound_generator(shared_registry, "random_encounters", {})
    got = gen.generate(3, 2026, shared_registry)
    spec = MonteCarloSpec(name="random_encounters", base="paper/head_on", runs=3, seed=2026, overrides=list(gen.params.overrides))
    want = samples(spec, shared_registry)
    assert [s.model_dump() for s in got] == [s.model_dump() for s in want]
    assert len({s.obstacles[0].position[0] for s in got}) == 3  # three different draws


def test_generate_command_writes_the_same_files_for_the_same_seed(usvlab_cmd, tmp_path):
    def gen(out, seed):
        p = subprocess.run(
            [*usvlab_cmd, "generate", "colreg", "--count", "4", "--seed", str(seed), "--out", str(out), "--set", "targets=[1,2]"],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert p.returncode == 0, p.stderr
        return {f.name: f.read_bytes() for f in sorted(out.iterdir())}

    a, b, c = gen(tmp_path / "a", 5), gen(tmp_path / "b", 5), gen(tmp_path / "c", 6)
    assert a == b and len(a) == 4
    assert a != c
    bad = subprocess.run(
        [*usvlab_cmd, "generate", "colreg", "--out", str(tmp_path / "d"), "--set", "tcpa=[50,10]"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert bad.returncode == 2 and "tcpa" in bad.stderr and "Traceback" not in bad.stderr


def test_suite_manifest_mixes_files_folders_and_generators(shared_registry, tmp_path):
    from usvlab.sim.templates import template_path

    (tmp_path / "suite.yaml").write_text(
        f"name: mix\nseed: 3\nitems:\n  - path: {template_path('paper/head_on')}\n"
        "  - generate: colreg\n    count: 3\n    params: {types: [head_on]}\n"
    )
    items = expand([tmp_path / "suite.yaml"], shared_registry)
    assert [s for s, _ in items] == ["mix"] * 4
    assert items[0][1].name == "head_on" and all("head_on" in sc.name for _, sc in items[1:])
    (tmp_path / "dup.yaml").write_text("name: dup\nitems:\n  - path: suite.yaml\n  - path: suite.yaml\n")
    with pytest.raises(UsvlabError, match="two scenarios are named"):
        expand([tmp_path / "dup.yaml"], shared_registry)
    (tmp_path / "bad.yaml").write_text("name: bad\nitems:\n  - generate: colreg\n    path: x\n")
    with pytest.raises(ConfigError, match="exactly one"):
        expand([tmp_path / "bad.yaml"], shared_registry)
