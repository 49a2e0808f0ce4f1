"""Plugin loading through entry points, registration contract, env switches."""


import pluggy
import pytest
from pydantic import Field

import usvlab
from usvlab import ComponentParams, GuidanceCommand, GuidanceLaw
from usvlab.errors import UnknownComponentError
from usvlab.registry import PluginError, make_registry

BUILTINS = {
    "plant": {"fossen3dof"},
    "traffic": {"constant_velocity"},
    "guidance": {"los"},
    "controller": {"pd"},
    "avoidance": {"none"},
}


def test_builtins_come_from_entry_points(registry):
    for family, names in BUILTINS.items():
        assert names <= set(registry.names(family))
        for n in names:
            info = registry.info(family, n)
            assert info.package == "usvlab" and info.version == usvlab.__version__
    assert registry.plugin_manager.get_plugin("fossen") is not None


def test_example_third_party_plugin_is_discovered_through_its_entry_point(registry):
    info = registry.info("guidance", "ilos")
    assert info.package == "usvlab-ilos"
    assert info.plugin == "ilos"
    assert info.cls.__module__ == "usvlab_ilos"


def test_unknown_name_suggests(registry):
    with pytest.raises(UnknownComponentError, match="Did you mean 'fossen3dof'"):
        registry.get("plant", "fosen3dof")


def test_autoload_can_be_disabled(monkeypatch):
    monkeypatch.setenv("USVLAB_DISABLE_PLUGIN_AUTOLOAD", "1")
    reg = make_registry()
    assert all(not reg.names(f) for f in BUILTINS)
    monkeypatch.setenv("USVLAB_PLUGINS", "usvlab_los")
    reg = make_registry()
    assert reg.names("guidance") == ["los"] and not reg.names("plant")


def test_blocked_plugins_are_not_loaded(monkeypatch):
    monkeypatch.setenv("USVLAB_BLOCK_PLUGINS", "ilos, pd")
    reg = make_registry()
    assert "ilos" not in reg.names("guidance") and not reg.names("controller")
    assert "los" in reg.names("guidance")


def test_broken_plugin_is_reported_and_others_keep_working(tmp_path, monkeypatch):
    dist = tmp_path / "broken_usv_plugin-0.3.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: broken-usv-plugin\nVersion: 0.3\n")
    (dist / "entry_points.txt").write_text("[usvlab]\nbroken = broken_usv_module\n")
    (tmp_path / "broken_usv_module.py").write_text("raise ImportError('missing dependency frobnicate')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.warns(RuntimeWarning, match="broken-usv-plugin"):
        reg = make_registry()
    assert [(f.entry_point, f.package) for f in reg.failed] == [("broken", "broken-usv-plugin")]
    assert "frobnicate" in reg.failed[0].error
    assert "fossen3dof" in reg.names("plant")


class Straight(GuidanceLaw):
    """Hold a fixed course (test component)."""

    name = "straight"

    class Params(ComponentParams):
        course: float = Field(0.0, description="rad")

    def reset(self, route, speed):
        self.speed = speed

    def update(self, t, eta, nu, dt):
        pass

    def guide(self, t, eta, nu):
        import numpy as np

        n = len(eta)
        return GuidanceCommand(np.full(n, self.speed), np.full(n, self.params.course), np.zeros(n), np.zeros(n))

    finished = False
    active_leg = 1


class GoodPlugin:
    @usvlab.hookimpl
    def usvlab_register_guidance(self, register):
        register(Straight)


def test_plugin_object_registered_into_fresh_manager(crossing_dict):
    reg = make_registry([GoodPlugin()])
    assert "straight" in reg.names("guidance")
    crossing_dict["components"] = {"guidance": {"kind": "straight", "params": {"course": 0.5}}}
    result = usvlab.run(usvlab.resolve_scenario(crossing_dict, registry=reg), registry=reg)
    assert abs(result.trajectory["psi"].iloc[-1] - 0.5) < 1e-3
    # a second fresh registry does not see it
    assert "straight" not in make_registry().names("guidance")


def test_hook_typo_is_refused():
    class Typo:
        @usvlab.hookimpl
        def usvlab_register_guidence(self, register):
            register(Straight)

    with pytest.raises(pluggy.PluginValidationError, match="usvlab_register_guidence"):
        make_registry([Typo()])


def test_registration_contract_is_enforced():
    class WrongFamily:
        @usvlab.hookimpl
        def usvlab_register_plants(self, register):
            register(Straight)

    with pytest.raises(PluginError, match="not a subclass of PlantModel"):
        make_registry([WrongFamily()])

    class Dup:
        @usvlab.hookimpl
        def usvlab_register_guidance(self, register):
            register(type("LOS2", (Straight,), {"name": "los"}))

    with pytest.raises(PluginError, match="registered twice"):
        make_registry([Dup()])

    class Loose(Straight):
        name = "loose"

        class Params(usvlab.ComponentParams):
            model_config = {"extra": "allow"}

    class LoosePlugin:
        @usvlab.hookimpl
        def usvlab_register_guidance(self, register):
            register(Loose)

    with pytest.raises(PluginError, match="forbid unknown fields"):
        make_registry([LoosePlugin()])
