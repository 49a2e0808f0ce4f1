"""Components cannot corrupt a run silently: what they are handed is read-only.

A component that writes into the own ship's state, the obstacles, the guidance command or the
forces it is given stops the run with a :class:`usvlab.SimulationError` naming its family and
kind (instead of a wrong result with status ok); a component that copies first, or reuses
arrays of its own, runs exactly as before.  The components are test plugins registered into a
fresh registry.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numba
import numpy as np
import pandas as pd
import pytest

import usvlab
from usvlab.app import api
from usvlab.contract.components import GuidanceCommand, Obstacles
from usvlab.contract.errors import SimulationError
from usvlab.sim.engine import simulate
from usvlab.sim.vessel import readonly, readonly_command, readonly_obstacles, wrote_read_only
from usvlab_fossen import Fossen3DOF
from usvlab_los import LOS
from usvlab_pd import PD
from usvlab_traffic import ConstantVelocity

ROOT = Path(__file__).resolve().parents[1]
HEAD_ON = ROOT / "scenarios" / "paper" / "head_on.yaml"
MULTI = ROOT / "scenarios" / "paper" / "multi_vessel.yaml"


# --------------------------------------------------------------------------- test components
class _Policy(usvlab.AvoidancePolicy):
    class Params(usvlab.ComponentParams):
        pass

    def decide(self, t, eta, nu, obstacles, command):
        if t >= 1.0:
            self.meddle(eta, nu, obstacles, command)
        return self.passes_through(command)

    def meddle(self, eta, nu, obstacles, command):
        raise NotImplementedError


class MovesOwnShip(_Policy):
    kind = "moves_own_ship"

    def meddle(self, eta, nu, obstacles, command):
        eta[0] += 1000.0


class SlowsOwnShip(_Policy):
    kind = "slows_own_ship"

    def meddle(self, eta, nu, obstacles, command):
        nu *= 0.5


class ZeroesObstacles(_Policy):
    kind = "zeroes_obstacles"

    def meddle(self, eta, nu, obstacles, command):
        obstacles.position[:] = 0.0


class ShrinksObstacles(_Policy):
    kind = "shrinks_obstacles"

    def meddle(self, eta, nu, obstacles, command):
        obstacles.length.fill(0.0)  # the constant-velocity model hands out its own array of lengths


class EditsCommand(_Policy):
    kind = "edits_command"

    def meddle(self, eta, nu, obstacles, command):
        command.heading[0] = 0.0


@numba.njit(cache=False)
def _shift_in_place(p):  # pragma: no cover - compiled
    p[0, 0] += 1.0


class CompiledMeddler(_Policy):
    kind = "compiled_meddler"

    def meddle(self, eta, nu, obstacles, command):
        _shift_in_place(obstacles.position)


class CopiesFirst(_Policy):
    """Well behaved: it changes copies of everything it is given, then passes the command through."""

    kind = "copies_first"

    def meddle(self, eta, nu, obstacles, command):
        for a in (eta, nu, obstacles.position, obstacles.velocity, obstacles.length, command.heading, command.speed):
            b = np.array(a)
            b += 1000.0


class LOSWritesState(LOS):
    kind = "los_writes_state"

    def update(self, t, eta, nu, dt):
        eta[2] = 0.0
        super().update(t, eta, nu, dt)


class LOSReusesBuffer(LOS):
    """Well behaved: returns the same arrays of its own every step, rewritten in place."""

    kind = "los_reuses_buffer"

    def guide(self, t, eta, nu):
        cmd = super().guide(t, eta, nu)
        if not hasattr(self, "_buf") or len(self._buf.speed) != len(cmd.speed):
            self._buf = GuidanceCommand(*(np.empty_like(a) for a in vars(cmd).values()))
        for mine, new in zip(vars(self._buf).values(), vars(cmd).values()):
            mine[:] = new
        return self._buf


class PDWritesState(PD):
    kind = "pd_writes_state"

    def control(self, eta, nu, speed, heading, yaw_rate):
        nu[:, 1] = 0.0
        return super().control(eta, nu, speed, heading, yaw_rate)


class PDReusesBuffer(PD):
    """Well behaved: writes its references (fresh copies) and returns one array of its own every step."""

    kind = "pd_reuses_buffer"

    def control(self, eta, nu, speed, heading, yaw_rate):
        heading += 0.0  # the references are the controller's own
        tau = super().control(eta, nu, speed, heading, yaw_rate)
        if len(tau) != 1:
            return tau
        if not hasattr(self, "_tau"):
            self._tau = np.empty((1, 3))
        self._tau[:] = tau
        return self._tau


class FossenClipsInPlace(Fossen3DOF):
    kind = "fossen_clips_in_place"

    def actuate(self, tau):
        np.clip(tau, -1e9, 1e9, out=tau)
        return super().actuate(tau)


class ConstantVelocityPushes(ConstantVelocity):
    kind = "cv_pushes_own_ship"

    def advance(self, t, dt, own_eta, own_nu):
        if t >= 1.0:
            own_eta[:2] -= 1.0


class ConstantVelocityReusesBuffers(ConstantVelocity):
    """Well behaved: the same position and velocity arrays every step, rewritten in place."""

    kind = "cv_reuses_buffers"

    def observe(self, t):
        fresh = super().observe(t)
        if not hasattr(self, "_pos"):
            self._pos, self._vel = fresh.position.copy(), fresh.velocity.copy()
        self._pos[:] = fresh.position
        self._vel[:] = fresh.velocity
        return Obstacles(fresh.names, self._pos, self._vel, fresh.length)


class Plugin:
    @usvlab.hookimpl
    def usvlab_register_avoidance(self, register):
        for cls in (
            MovesOwnShip,
            SlowsOwnShip,
            ZeroesObstacles,
            ShrinksObstacles,
            EditsCommand,
            CompiledMeddler,
            CopiesFirst,
        ):
            register(cls)

    @usvlab.hookimpl
    def usvlab_register_guidance(self, register):
        register(LOSWritesState)
        register(LOSReusesBuffer)

    @usvlab.hookimpl
    def usvlab_register_controllers(self, register):
        register(PDWritesState)
        register(PDReusesBuffer)

    @usvlab.hookimpl
    def usvlab_register_plants(self, register):
        register(FossenClipsInPlace)

    @usvlab.hookimpl
    def usvlab_register_traffic(self, register):
        register(ConstantVelocityPushes)
        register(ConstantVelocityReusesBuffers)


@pytest.fixture(scope="module")
def reg():
    return usvlab.make_registry([Plugin()])


def scenario(reg, path=HEAD_ON, **kinds):
    sc = usvlab.load_scenario(path, ["duration=20"], registry=reg)
    for family, kind in kinds.items():
        sc = sc.with_component(family, kind, registry=reg)
    return sc


def failure(reg, **kinds) -> SimulationError:
    with pytest.raises(SimulationError) as ei:
        usvlab.run(scenario(reg, **kinds), registry=reg)
    return ei.value


# --------------------------------------------------------------------------- writes are refused, naming the writer
@pytest.mark.parametrize(
    "kind, given",
    [
        ("moves_own_ship", "the own ship's state"),
        ("slows_own_ship", "the own ship's state"),
        ("zeroes_obstacles", "the obstacles"),
        ("shrinks_obstacles", "the obstacles"),
        ("edits_command", "the guidance command"),
        ("compiled_meddler", "the obstacles"),
    ],
)
def test_a_policy_writing_into_its_inputs_fails_the_run_naming_it(reg, kind, given):
    err = failure(reg, avoidance=kind)
    assert err.component == "avoidance" and err.time == pytest.approx(1.0)
    assert f"avoidance policy {kind!r} wrote into an array it was given read-only" in str(err)
    assert given in str(err)


@pytest.mark.parametrize(
    "family, kind, noun",
    [
        ("guidance", "los_writes_state", "guidance law"),
        ("controller", "pd_writes_state", "controller"),
        ("plant", "fossen_clips_in_place", "plant"),
        ("traffic", "cv_pushes_own_ship", "traffic model"),
    ],
)
def test_every_family_is_named_when_it_writes_into_what_it_was_given(reg, family, kind, noun):
    err = failure(reg, **{family: kind})
    assert err.component == family
    assert f"{noun} {kind!r} wrote into an array it was given read-only" in str(err), str(err)


def test_an_obstacle_vessels_policy_is_named_too(reg):
    sc = scenario(reg, MULTI).with_component(
        "traffic", "reactive", {"avoidance": {"kind": "zeroes_obstacles", "params": {}}}, registry=reg
    )
    with pytest.raises(SimulationError) as ei:
        usvlab.run(sc, registry=reg)
    first = sc.obstacles[0].name
    assert ei.value.component == f"traffic {first} avoidance"
    assert "avoidance policy 'zeroes_obstacles' wrote into an array it was given read-only" in str(ei.value)


def test_a_batch_reports_the_run_as_failed_with_the_reason(reg, tmp_path):
    outcomes, _ = api.compare(scenario(reg), ["moves_own_ship", "none"], tmp_path / "out", registry=reg, workers=1, figures=False)
    by_policy = {o.avoidance: o for o in outcomes}
    assert by_policy["none"].ok
    bad = by_policy["moves_own_ship"]
    assert not bad.ok and "'moves_own_ship' wrote into an array it was given read-only" in (bad.error or "")


# --------------------------------------------------------------------------- well-behaved components are unchanged
def trajectory(reg, path=HEAD_ON, **kinds) -> pd.DataFrame:
    return usvlab.run(scenario(reg, path, **kinds), registry=reg).trajectory


def test_copying_before_changing_changes_nothing(reg):
    pd.testing.assert_frame_equal(
        trajectory(reg, avoidance="copies_first"), trajectory(reg, avoidance="none"), check_categorical=False
    )


@pytest.mark.parametrize(
    "family, mine, builtin",
    [
        ("guidance", "los_reuses_buffer", "los"),
        ("controller", "pd_reuses_buffer", "pd"),
        ("traffic", "cv_reuses_buffers", "constant_velocity"),
    ],
)
def test_components_reusing_their_own_arrays_run_as_before(reg, family, mine, builtin):
    # the views handed on are read-only; the component's own arrays stay writable
    ours = trajectory(reg, MULTI, **{family: mine})
    pd.testing.assert_frame_equal(ours, trajectory(reg, MULTI, **{family: builtin}))


# --------------------------------------------------------------------------- the views themselves
def test_the_views_share_memory_and_refuse_writes():
    p, v, length = np.ones((2, 2)), np.zeros((2, 2)), np.full(2, 8.0)
    seen = readonly_obstacles(Obstacles(["a", "b"], p, v, length))  # type: ignore[arg-type]
    assert seen.names == ("a", "b") and isinstance(seen, Obstacles)
    for mine, theirs in ((p, seen.position), (v, seen.velocity), (length, seen.length)):
        assert np.shares_memory(mine, theirs) and not theirs.flags.writeable and mine.flags.writeable
        with pytest.raises(ValueError, match="read-only") as ei:
            theirs[...] = 1.0
        assert wrote_read_only(ei.value)
    p[0, 0] = 5.0  # the owner keeps writing its array; the view follows
    assert seen.position[0, 0] == 5.0
    cmd = GuidanceCommand(np.ones(1), np.zeros(1), np.zeros(1), np.zeros(1), np.full(1, 0.5))
    shown = readonly_command(cmd)
    assert vars(shown).keys() == vars(cmd).keys() and isinstance(shown, GuidanceCommand)
    for mine, theirs in zip(vars(cmd).values(), vars(shown).values()):
        assert np.shares_memory(mine, theirs) and not theirs.flags.writeable and mine.flags.writeable
    assert readonly_command(GuidanceCommand(np.ones(1), np.zeros(1), np.zeros(1), np.zeros(1))).path_angle is None
    assert not readonly([1.0, 2.0]).flags.writeable
    assert not wrote_read_only(ValueError("something else"))


def test_the_vessel_hands_out_its_state_read_only(reg):
    vessel = simulate(scenario(reg), reg).vessel
    for a in (vessel.eta, vessel.nu, vessel.tau):
        assert not a.flags.writeable
        with pytest.raises(ValueError, match="read-only"):
            a[0] = 1.0


@dataclasses.dataclass(frozen=True)
class TaggedObstacles(Obstacles):
    """What a traffic model and a policy of one plugin might exchange: one more field."""

    tags: tuple[str, ...] = ()


@dataclasses.dataclass(frozen=True)
class CommandWithSpeedLimit(GuidanceCommand):
    speed_limit: float = 0.0


def test_subclasses_keep_their_type_and_fields():
    p = np.ones((1, 2))
    seen = readonly_obstacles(TaggedObstacles(("a",), p, p.copy(), np.ones(1), tags=("ferry",)))
    assert type(seen) is TaggedObstacles and seen.tags == ("ferry",)
    assert np.shares_memory(seen.position, p) and not seen.position.flags.writeable
    one = np.ones(1)
    shown = readonly_command(CommandWithSpeedLimit(one, one, one, one, speed_limit=3.0))
    assert type(shown) is CommandWithSpeedLimit and shown.speed_limit == 3.0 and not shown.speed.flags.writeable
