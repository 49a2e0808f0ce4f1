"""The conformance checker: every registered component passes; a broken one is caught."""

import subprocess

import numpy as np
import pytest

import usvlab
from usvlab import ComponentParams, GuidanceCommand
from usvlab.sim.registry import make_registry
from usvlab.study.conformance import check_all, check_component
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


def _heavy_fossen():
    from usvlab_fossen import Fossen3DOF

    class Heavy(Fossen3DOF):
        """A Fossen plant whose surge damping is doubled by overriding nu_dot (test component)."""

        kind = "heavy_fossen"

        def nu_dot(self, eta, nu, tau):
            out = np.array(super().nu_dot(eta, nu, tau))
            out[..., 0] -= 2e-2 * np.asarray(nu)[..., 0]
            return out

    return Heavy


class CarelessRollouts:
    """Offers the compiled Fossen + PD rollout for any Fossen subclass: it would ignore the override."""

    @usvlab.hookimpl
    def usvlab_closed_loop_rollout(self, plant, controller, integrator):
        from usvlab_fossen import Fossen3DOF
        from usvlab_pd import PD
        from usvlab_pd.rollout import FossenPDRollout

        if isinstance(plant, Fossen3DOF) and type(controller) is PD and integrator == "semi_implicit_euler":
            return FossenPDRollout(plant, controller)
        return None


def test_a_compiled_rollout_that_ignores_a_plant_override_is_flagged():
    heavy = _heavy_fossen()

    class Plugin:
        @usvlab.hookimpl
        def usvlab_register_plants(self, register):
            register(heavy)

    honest = make_registry([Plugin()])
    assert [p for p in check_component(honest, "plant", "heavy_fossen") if "rollout" in p] == []  # the reference is used
    careless = make_registry([Plugin(), CarelessRollouts()])
    problems = [p for p in check_component(careless, "plant", "heavy_fossen") if "compiled rollout" in p]
    assert len(problems) == 1 and "Heavy" in problems[0] and "semi_implicit_euler" in problems[0]
    assert check_component(careless, "plant", "fossen3dof") == []  # the exact class: the kernel is right
