"""Plugin loading through entry points, registration contract, env switches."""

import subprocess

import pytest
from pydantic import Field

import usvlab
from usvlab import ComponentParams, GuidanceCommand, GuidanceLaw
from usvlab.contract.errors import UnknownComponentError
from usvlab.sim.registry import PluginError, make_registry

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


@pytest.mark.example_plugin
def test_example_third_party_plugin_is_discovered_through_its_entry_point(registry):
    info = registry.info("guidance", "ilos")
    assert info.package == "usvlab-ilos"
    assert info.plugin == "ilos"
    assert info.cls.__module__ == "usvlab_ilos"


def test_unknown_name_suggests(registry):
    with pytest.raises(UnknownComponentError, match="Did you mean 'fossen3dof'"):
        registry.get("plant", "fosen3dof")


@pytest.mark.example_plugin
def test_disabling_autoload_drops_third_party_plugins_only(monkeypatch):
    monkeypatch.setenv("USVLAB_DISABLE_PLUGIN_AUTOLOAD", "1")
    reg = make_registry()
    for family, names in BUILTINS.items():
        assert names <= set(reg.names(family))
    assert "ilos" not in reg.names("guidance")
    monkeypatch.setenv("USVLAB_PLUGINS", "usvlab_ilos")
    assert "ilos" in make_registry().names("guidance")


@pytest.mark.example_plugin
def test_blocked_plugins_are_not_loaded(monkeypatch):
    monkeypatch.setenv("USVLAB_BLOCK_PLUGINS", "ilos, pd")
    reg = make_registry()
    assert "ilos" not in reg.names("guidance") and not reg.names("controller")
    assert "los" in reg.names("guidance")


def fake_distribution(root, name, module, source):
    """A plugin package on ``sys.path``: its metadata (with a ``usvlab`` entry point) and its module."""
    dist = root / f"{name.replace('-', '_')}-0.3.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 0.3\n")
    (dist / "entry_points.txt").write_text(f"[usvlab]\n{module} = {module}\n")
    (root / f"{module}.py").write_text(source)


BROKEN = {
    "import": "raise ImportError('missing dependency frobnicate')\n",
    "typo": "import usvlab\n\n@usvlab.hookimpl\ndef usvlab_register_guidence(register):\n    pass\n",
    "raises": "import usvlab\n\n@usvlab.hookimpl\ndef usvlab_register_plants(register):\n    raise RuntimeError('boom')\n",
    "duplicate": (
        "import usvlab\nfrom usvlab_los import LOS\n\nclass Again(LOS):\n    kind = 'los'\n\n"
        "@usvlab.hookimpl\ndef usvlab_register_guidance(register):\n    register(Again)\n"
    ),
}
REASONS = {"import": "frobnicate", "typo": "usvlab_register_guidence", "raises": "boom", "duplicate": "registered twice"}


@pytest.mark.parametrize("how", sorted(BROKEN))
def test_broken_plugin_is_reported_and_skipped_while_the_others_work(tmp_path, monkeypatch, how):
    fake_distribution(tmp_path, "broken-usv-plugin", f"broken_{how}", BROKEN[how])
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.warns(RuntimeWarning, match="broken-usv-plugin"):
        reg = make_registry()
    assert [(f.entry_point, f.package) for f in reg.failed] == [(f"broken_{how}", "broken-usv-plugin")]
    assert REASONS[how] in reg.failed[0].error
    for family, names in BUILTINS.items():
        assert names <= set(reg.names(family))
    assert reg.info("guidance", "los").package == "usvlab"  # the duplicate did not replace the built-in


def test_check_command_names_a_plugin_that_failed_to_load(tmp_path, usvlab_cmd):
    import os

    fake_distribution(tmp_path, "broken-usv-plugin", "broken_typo", BROKEN["typo"])
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}
    p = subprocess.run([*usvlab_cmd, "check", "guidance/los"], capture_output=True, text=True, env=env, timeout=300)
    assert p.returncode == 1
    assert "ok   guidance/los" in p.stdout
    assert "broken_typo" in p.stdout and "broken-usv-plugin" in p.stdout and "usvlab_register_guidence" in p.stdout
    assert "Traceback" not in p.stderr
    listing = subprocess.run([*usvlab_cmd, "plugins", "--family", "guidance"], capture_output=True, text=True, env=env)
    assert listing.returncode == 0 and "los" in listing.stdout and "broken_typo" in listing.stderr


class Straight(GuidanceLaw):
    """Hold a fixed heading (test component)."""

    kind = "straight"

    class Params(ComponentParams):
        heading: float = Field(0.0, description="rad")

    def reset(self, route, speed):
        self.speed = speed

    def update(self, t, eta, nu, dt):
        pass

    def guide(self, t, eta, nu):
        import numpy as np

        n = len(eta)
        return GuidanceCommand(np.full(n, self.speed), np.full(n, self.params.heading), np.zeros(n), np.zeros(n))

    finished = False
    active_leg = 1


class GoodPlugin:
    @usvlab.hookimpl
    def usvlab_register_guidance(self, register):
        register(Straight)


def test_plugin_object_registered_into_fresh_manager(crossing_dict):
    reg = make_registry([GoodPlugin()])
    assert "straight" in reg.names("guidance")
    crossing_dict["components"] = {"guidance": {"kind": "straight", "params": {"heading": 0.5}}}
    result = usvlab.run(usvlab.resolve_scenario(crossing_dict, registry=reg), registry=reg)
    assert abs(result.trajectory["psi"].iloc[-1] - 0.5) < 1e-3
    # a second fresh registry does not see it
    assert "straight" not in make_registry().names("guidance")


def test_hook_typo_in_an_explicit_plugin_is_refused():
    class Typo:
        @usvlab.hookimpl
        def usvlab_register_guidence(self, register):
            register(Straight)

    with pytest.raises(PluginError, match="usvlab_register_guidence"):
        make_registry([Typo()])


def test_registry_travels_to_worker_processes_with_its_plugins():
    import pickle

    reg = make_registry([GoodPlugin()])
    again = pickle.loads(pickle.dumps(reg))
    assert "straight" in again.names("guidance") and again.names("guidance") == reg.names("guidance")
    assert again is not reg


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
            register(type("LOS2", (Straight,), {"kind": "los"}))

    with pytest.raises(PluginError, match="registered twice"):
        make_registry([Dup()])

    class Loose(Straight):
        kind = "loose"

        class Params(usvlab.ComponentParams):
            model_config = {"extra": "allow"}

    class LoosePlugin:
        @usvlab.hookimpl
        def usvlab_register_guidance(self, register):
            register(Loose)

    with pytest.raises(PluginError, match="forbid unknown fields"):
        make_registry([LoosePlugin()])
