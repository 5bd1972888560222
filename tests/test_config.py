from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import pytest

from crowdnav_geo.config import apply_overrides, config_to_dict
from crowdnav_geo.errors import ConfigError


@dataclass(frozen=True)
class Robot:
    radius: float = 0.3  # [m]
    kind: Literal["holonomic", "unicycle"] = "holonomic"

    def __post_init__(self) -> None:
        if self.radius <= 0:
            raise ValueError(f"radius must be > 0 [m], got {self.radius}")


@dataclass(frozen=True)
class Env:
    robot: Robot = field(default_factory=Robot)
    num_humans: int = 10
    goal: tuple[float, float] = (0.0, 4.0)
    note: str | None = None


def test_nested_overrides_and_coercion() -> None:
    config = apply_overrides(Env(), {"robot": {"radius": 1}, "num_humans": 3, "goal": [1, 2]})
    assert config == Env(robot=Robot(radius=1.0), num_humans=3, goal=(1.0, 2.0))
    assert isinstance(config.robot.radius, float)
    assert Env().num_humans == 10  # defaults untouched


def test_unknown_key_is_named_with_a_suggestion() -> None:
    with pytest.raises(ConfigError, match=r"config\.robot: unknown key 'radus'.*'radius'"):
        apply_overrides(Env(), {"robot": {"radus": 0.2}})
    with pytest.raises(ConfigError, match="unknown key 'humans'"):
        apply_overrides(Env(), {"humans": 5})


@pytest.mark.parametrize(
    ("overrides", "words"),
    [
        ({"num_humans": 2.5}, "expected an integer"),
        ({"num_humans": True}, "expected an integer"),
        ({"robot": {"kind": "tank"}}, "not one of"),
        ({"goal": [1.0]}, "expected 2 items"),
        ({"robot": {"radius": -1}}, "radius must be > 0"),
        ({"robot": 3}, "expected a dict"),
    ],
)
def test_bad_values(overrides: dict, words: str) -> None:
    with pytest.raises(ConfigError, match=words):
        apply_overrides(Env(), overrides)


def test_to_dict_round_trip() -> None:
    config = apply_overrides(Env(), {"note": "x"})
    assert apply_overrides(Env(), config_to_dict(config)) == config


def test_config_to_dict_is_asdict_with_lists_and_shares_nothing():
    import dataclasses

    from crowdnav_geo.envs.config import make_env_config

    config = make_env_config("circle_crossing", {"action": {"base_planner_options": {"k": (1, 2)}}})
    plain = config_to_dict(config)

    def lists(value):
        if isinstance(value, dict):
            return {k: lists(v) for k, v in value.items()}
        if isinstance(value, list | tuple):
            return [lists(v) for v in value]
        return value

    assert plain == lists(dataclasses.asdict(config))
    assert plain["action"]["base_planner_options"] == {"k": [1, 2]}
    plain["action"]["base_planner_options"]["k"].append(3)
    plain["reward"]["collision"] = -1e9
    assert config.action.base_planner_options == {"k": (1, 2)}  # the config is untouched
    assert config_to_dict(config)["reward"] != plain["reward"]
