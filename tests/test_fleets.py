"""The batches of the native vector environment: guidance and traffic fleets give what their components give, row by row."""

from __future__ import annotations

import itertools

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from usvlab import VesselState
from usvlab.sim.registry import default_registry
from usvlab_los import LOS
from usvlab_los.fleet import LOSFleet, takes
from usvlab_traffic import ConstantVelocity, ReactiveTraffic

coord = st.floats(-500.0, 500.0, allow_nan=False)
point = st.tuples(coord, coord)
route = st.lists(point, min_size=2, max_size=5).filter(lambda r: all(a != b for a, b in itertools.pairwise(r)))


def _law(points, passing: bool, stop: bool, lookahead: float) -> LOS:
    law = LOS({"lookahead": lookahead, "acceptance_radius": 30.0, "switch_on_passing": passing,
               "after_last": "stop" if stop else "hold_course"})  # fmt: skip
    law.reset(np.array(points, dtype=float), 3.0)
    return law


@given(
    st.lists(st.tuples(route, st.booleans(), st.booleans(), st.floats(5.0, 100.0)), min_size=1, max_size=4),
    st.lists(st.lists(point, min_size=4, max_size=4), min_size=1, max_size=12),
)
def test_the_los_fleet_steps_every_row_as_its_own_law(specs, walk):
    laws = [_law(*s) for s in specs]
    twins = [_law(*s) for s in specs]
    fleet = LOSFleet(twins)
    n = len(laws)
    for states in walk:
        eta = np.array([[x, y, 0.3] for x, y in (states * n)[:n]])
        nu = np.zeros((n, 3))
        rows = np.array([i % 2 == 0 or len(walk) > 3 for i in range(n)])
        for i, law in enumerate(laws):
            if rows[i]:
                law.update(0.0, eta[i], nu[i], 0.1)
        fleet.update(np.zeros(n), eta, nu, 0.1, rows)
        cmd = fleet.guide(np.zeros(n), eta, nu)
        for i, law in enumerate(laws):
            own = law.guide(0.0, eta[i : i + 1], nu[i : i + 1])
            assert twins[i].active_leg == law.active_leg and twins[i].finished == law.finished == fleet.finished[i]
            np.testing.assert_allclose(cmd.heading[i], own.heading[0], atol=1e-12)
            np.testing.assert_allclose(cmd.cross_track_error[i], own.cross_track_error[0], atol=1e-9)
            np.testing.assert_allclose(cmd.path_angle[i], own.path_angle[0], atol=1e-12)
            assert cmd.speed[i] == own.speed[0]


def test_the_fleets_take_their_own_kinds_only():
    reg = default_registry()
    law = _law([(0.0, 0.0), (100.0, 0.0)], False, False, 40.0)
    assert takes(law) and reg.guidance_fleet([law, law]) is not None

    class Bent(LOS):
        def guide(self, t, eta, nu):  # a law of its own: the fleet must not compute it
            return super().guide(t, eta, nu)

    bent = Bent()
    bent.reset(np.array([[0.0, 0.0], [100.0, 0.0]]), 2.0)
    assert not takes(bent) and reg.guidance_fleet([law, bent]) is None
    fleet = reg.guidance_fleet([law])
    assert fleet is not None and not fleet.replace(0, bent)
    cv, reactive = ConstantVelocity(), ReactiveTraffic()
    cv.reset([VesselState("a", np.zeros(2), 0.0, 1.0, 8.0)], np.random.default_rng(0))
    assert reg.traffic_fleet([cv]) is not None and reg.traffic_fleet([cv, reactive]) is None


@given(st.lists(st.lists(st.tuples(point, st.floats(0.0, 6.0), st.floats(-3.2, 3.2)), max_size=4), min_size=1, max_size=4),
       st.lists(st.floats(0.0, 300.0), min_size=1, max_size=4))  # fmt: skip
def test_the_constant_velocity_fleet_observes_every_row_as_its_own_model(rows, times):
    models = []
    for i, vessels in enumerate(rows):
        m = ConstantVelocity()
        m.reset([VesselState(f"o{j}", np.array(p), h, s, 8.0) for j, (p, s, h) in enumerate(vessels)], np.random.default_rng(i))
        models.append(m)
    fleet = default_registry().traffic_fleet(models)
    assert fleet is not None
    n, width = len(models), max(len(v) for v in rows)
    t = np.array((times * n)[:n])
    pos, vel = np.full((n, width + 1, 2), 7.0), np.full((n, width + 1, 2), 7.0)
    moving = np.arange(n) % 2 == 0
    fleet.observe(t, moving, pos, vel)
    for i, m in enumerate(models):
        k = len(rows[i])
        if moving[i]:
            seen = m.observe(float(t[i]))
            assert np.array_equal(pos[i, :k], seen.position) and np.array_equal(vel[i, :k], seen.velocity)
        else:
            assert (pos[i] == 7.0).all()  # a row not asked for is left as it was
