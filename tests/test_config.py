"""Scenario configs: validation errors, overrides, compose round trip."""

import math
import textwrap

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from usvlab.contract.errors import ConfigError
from usvlab.sim.config import Scenario, apply_overrides, load_scenario, resolve_scenario


def write(tmp_path, text, name="s.yaml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


def problems(exc: ConfigError) -> dict[str, str]:
    return dict(exc.problems)


def test_defaults_are_filled_and_explicit(crossing_dict):
    sc = resolve_scenario(crossing_dict)
    assert sc.components.guidance.kind == "los"
    assert sc.components.guidance.params == {
        "lookahead": 40.0,
        "acceptance_radius": 10.0,
        "after_last": "hold_course",
        "switch_on_passing": False,
    }
    assert sc.components.plant.params["m33"] == 19703.0
    assert sc.own_ship.cruise_speed == 4.0
    assert sc.engine.integrator == "semi_implicit_euler"


def test_unknown_component_suggests_close_match(crossing_dict):
    crossing_dict["components"] = {"guidance": {"kind": "lso"}}
    with pytest.raises(ConfigError) as ei:
        resolve_scenario(crossing_dict, source="my.yaml")
    msg = str(ei.value)
    assert "my.yaml" in msg and "components.guidance.kind" in msg and "Did you mean 'los'" in msg


def test_mistyped_param_names_file_field_and_suggestion(tmp_path):
    p = write(
        tmp_path,
        """
        name: x
        duration: 10
        own_ship: {position: [0, 0], heading: 0, speed: 2, waypoints: [[0, 0], [100, 0]]}
        components:
          guidance: {kind: los, params: {lookahed: 30}}
    """,
    )
    with pytest.raises(ConfigError) as ei:
        load_scenario(p)
    assert ei.value.source == str(p)
    field, msg = ei.value.problems[0]
    assert field == "components.guidance.params.lookahed"
    assert "did you mean 'lookahead'" in msg


def test_wrong_type_names_field_and_input(tmp_path):
    p = write(
        tmp_path,
        """
        name: x
        duration: 10
        own_ship: {position: [0, 0], heading: 0, speed: fast, waypoints: [[0, 0], [100, 0]]}
    """,
    )
    with pytest.raises(ConfigError) as ei:
        load_scenario(p)
    assert "own_ship.speed" in problems(ei.value)
    assert "'fast'" in problems(ei.value)["own_ship.speed"]


def test_unknown_top_level_field(tmp_path, crossing_dict):
    crossing_dict["durration"] = 3
    with pytest.raises(ConfigError) as ei:
        resolve_scenario(crossing_dict)
    assert "did you mean 'duration'" in problems(ei.value)["durration"]


def test_malformed_yaml_reports_line(tmp_path):
    p = write(tmp_path, "name: x\nown_ship: [1, 2\n")
    with pytest.raises(ConfigError) as ei:
        load_scenario(p)
    assert "malformed YAML" in str(ei.value) and "line" in str(ei.value) and str(p) in str(ei.value)


@pytest.mark.parametrize(
    "patch, field, needle",
    [
        ({"dt": -0.1}, "dt", "greater than 0"),
        ({"duration": 0.05}, "", "at least one sampling period"),
        ({"own_ship": {"position": [0, 0], "heading": 0, "speed": 1, "waypoints": [[0, 0]]}}, "own_ship.waypoints", "at least 2"),
        (
            {"own_ship": {"position": [0, 0], "heading": 0, "speed": -1, "waypoints": [[0, 0], [1, 1]]}},
            "own_ship.speed",
            "greater than or equal to 0",
        ),
    ],
)
def test_impossible_values(crossing_dict, patch, field, needle):
    crossing_dict.update(patch)
    with pytest.raises(ConfigError) as ei:
        resolve_scenario(crossing_dict)
    assert any(f == field and needle in m for f, m in ei.value.problems), ei.value.problems


def test_duplicate_obstacle_names(crossing_dict):
    crossing_dict["obstacles"] = crossing_dict["obstacles"] * 2
    with pytest.raises(ConfigError, match="unique"):
        resolve_scenario(crossing_dict)


def test_missing_file():
    with pytest.raises(ConfigError, match="file not found"):
        load_scenario("does/not/exist.yaml")


def test_toml_and_heading_deg(tmp_path):
    p = write(
        tmp_path,
        """
        name = "t"
        duration = 10.0
        [own_ship]
        position = [0.0, 0.0]
        heading_deg = 90.0
        speed = 3.0
        waypoints = [[0.0, 0.0], [0.0, 100.0]]
    """,
        "s.toml",
    )
    sc = load_scenario(p)
    assert math.isclose(sc.own_ship.heading, math.pi / 2)


def test_overrides_set_nested_values_and_list_items(crossing_dict):
    data = apply_overrides(
        crossing_dict,
        [
            "components.guidance.params.lookahead=30",
            "obstacles.0.speed=2.5",
            "engine.integrator=rk4",
        ],
    )
    sc = resolve_scenario(data)
    assert sc.components.guidance.params["lookahead"] == 30.0
    assert sc.obstacles[0].speed == 2.5
    assert sc.engine.integrator == "rk4"
    assert crossing_dict["obstacles"][0]["speed"] == 3.0  # the input is not mutated
    with pytest.raises(ConfigError, match="out of range"):
        apply_overrides(crossing_dict, ["obstacles.3.speed=1"])
    with pytest.raises(ConfigError, match=r"dotted\.path=value"):
        apply_overrides(crossing_dict, ["lookahead"])


finite = st.floats(-500, 500, allow_nan=False)


@settings(max_examples=40)
@given(
    lookahead=st.floats(1.0, 200.0),
    kpu=st.floats(0.01, 2.0),
    m11=st.floats(100.0, 1e5),
    integrator=st.sampled_from(["semi_implicit_euler", "rk4"]),
    pos=st.tuples(finite, finite),
    n_obs=st.integers(0, 3),
)
def test_composed_config_loads_back_to_same_model(tmp_path_factory, lookahead, kpu, m11, integrator, pos, n_obs):
    data = {
        "name": "roundtrip",
        "duration": 50.0,
        "own_ship": {"position": list(pos), "heading": 0.3, "speed": 3.0, "waypoints": [list(pos), [pos[0] + 100, pos[1]]]},
        "obstacles": [{"name": f"OV{i}", "position": [i * 10.0, 5.0], "heading": 1.0, "speed": 1.0} for i in range(n_obs)],
        "engine": {"integrator": integrator},
        "components": {
            "guidance": {"kind": "los", "params": {"lookahead": lookahead}},
            "controller": {"kind": "pd", "params": {"K_pu": kpu}},
            "plant": {"kind": "fossen3dof", "params": {"m11": m11}},
        },
    }
    sc = resolve_scenario(data)
    path = tmp_path_factory.mktemp("c") / "composed.yaml"
    path.write_text(sc.to_yaml())
    again = load_scenario(path)
    assert again == sc
    # every default is spelled out in the written file
    written = yaml.safe_load(path.read_text())
    assert set(written["components"]["plant"]["params"]) == set(sc.components.plant.params)
    assert "engine" in written and "evaluation" in written


def test_schema_is_the_pydantic_model():
    schema = Scenario.model_json_schema()
    assert {"name", "duration", "dt", "own_ship", "obstacles", "components"} <= set(schema["properties"])


def test_switching_components_happens_on_objects_not_yaml_strings(crossing_dict):
    sc = resolve_scenario(crossing_dict)
    vo = sc.with_component("avoidance", "vo", {"gamma": 30.0})
    assert vo.component("avoidance").kind == "vo" and vo.component("avoidance").params["gamma"] == 30.0
    assert sc.component("avoidance").kind == "none"  # the original is untouched
    # a kind that YAML would read as a boolean stays a string
    with pytest.raises(ConfigError, match="unknown avoidance component 'no'"):
        sc.with_component("avoidance", "no")
    with pytest.raises(ConfigError, match="unknown field 'gama'"):
        sc.with_component("avoidance", "pvo", {"gama": 3})
    same = vo.with_component("avoidance", "vo")  # same kind: its parameters are kept
    assert same.component("avoidance").params["gamma"] == 30.0
