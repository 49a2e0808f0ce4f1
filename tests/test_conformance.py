"""The conformance checker: every registered component passes; a broken one is caught."""

import subprocess

import numpy as np
import pytest

import usvlab
from usvlab import ComponentParams, GuidanceCommand
from usvlab.conformance import check_all, check_component
from usvlab.registry import make_registry
from usvlab_los import LOS


@pytest.mark.example_plugin
@pytest.mark.slow
def test_every_registered_component_conforms(shared_registry):
    results = check_all(shared_registry)
    assert ("guidance", "ilos") in results and ("avoidance", "pvo") in results
    assert {k: v for k, v in results.items() if v} == {}


class Sloppy(LOS):
    """A guidance law with an undocumented parameter and scalar outputs (test component)."""

    kind = "sloppy"

    class Params(LOS.Params):
        gain: float = 1.0

    def reset(self, route, speed):
        super().reset(route, speed)

    def guide(self, t, eta, nu):
        return GuidanceCommand(np.float64(self.speed), np.float64(0.0), np.float64(0.0), np.float64(0.0))


class Forgetful(usvlab.AvoidancePolicy):
    """Ignores the guidance command (test component)."""

    kind = "forgetful"

    class Params(ComponentParams):
        pass

    def decide(self, t, eta, nu, obstacles, command):
        return usvlab.AvoidanceDecision(1.0, 0.0, "path_following")


class BadPlugin:
    @usvlab.hookimpl
    def usvlab_register_guidance(self, register):
        register(Sloppy)

    @usvlab.hookimpl
    def usvlab_register_avoidance(self, register):
        register(Forgetful)


@pytest.fixture(scope="module")
def bad_registry():
    return make_registry([BadPlugin()])


def test_broken_guidance_is_caught(bad_registry):
    problems = check_component(bad_registry, "guidance", "sloppy")
    assert any("'gain' has no description" in p for p in problems)
    assert any("guide().speed has shape ()" in p for p in problems)


def test_policy_ignoring_the_command_is_caught(bad_registry):
    problems = check_component(bad_registry, "avoidance", "forgetful")
    assert problems == ["with no obstacle the guidance's (u_d, psi_d) must pass through"]


@pytest.mark.example_plugin
@pytest.mark.slow
def test_check_command(usvlab_cmd):
    p = subprocess.run([*usvlab_cmd, "check", "avoidance/pvo", "guidance/ilos"], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr
    assert "ok   avoidance/pvo (usvlab" in p.stdout and "ok   guidance/ilos (usvlab-ilos" in p.stdout
    bad = subprocess.run([*usvlab_cmd, "check", "avoidance/pov"], capture_output=True, text=True)
    assert bad.returncode != 0 and "Did you mean 'pvo'" in bad.stderr


class Cruiser(usvlab.AvoidancePolicy):
    """Declares a single mode 'cruise' but no passive mode among its modes (test component)."""

    kind = "cruiser"
    modes = ("cruise",)

    class Params(ComponentParams):
        pass

    def decide(self, t, eta, nu, obstacles, command):
        return self.passes_through(command, "cruise")


class CruiserPlugin:
    @usvlab.hookimpl
    def usvlab_register_avoidance(self, register):
        register(Cruiser)


def test_policy_without_a_declared_passive_mode_is_caught():
    problems = check_component(make_registry([CruiserPlugin()]), "avoidance", "cruiser")
    assert any("passive_modes" in p and "'cruise'" in p for p in problems)
    assert any("with no obstacle the mode must be passive" in p for p in problems)
