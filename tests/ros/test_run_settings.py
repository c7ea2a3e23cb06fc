"""One declaration per run setting: the CLI flags, the learner node's ROS parameters and the checks come from it."""

from __future__ import annotations

import pytest
import rclpy
from rclpy.context import Context
from rclpy.node import Node

from ros_nodes.learner_node import read_parameters
from ros_nodes.ros_env import ReacherEnvConfig
from sslrl.cli import build_parser
from sslrl.setting_flags import given_settings
from sslrl_core.config import ConfigError, TrainConfig, load_agent_config
from sslrl_core.run_config import RunOptions, train_config_for
from sslrl_core.settings import declared

ALL = (TrainConfig, RunOptions, ReacherEnvConfig)
UNIT_SUFFIXES = {"_s": "s", "_m": "m", "_mb": "MB"}


def _train_parser():
    parser = build_parser()
    return next(a for a in parser._subparsers._group_actions if a.dest == "command").choices["train"]


@pytest.fixture
def ros_node():
    made = []

    def make(**params):
        context = Context()
        args = ["--ros-args", *[x for k, v in params.items() for x in ("-p", f"{k}:={v}")]]
        rclpy.init(args=args, context=context)
        node = Node("learner", context=context)
        made.append((context, node))
        return node

    yield make
    for context, node in made:
        node.destroy_node()
        context.try_shutdown()


def test_every_setting_has_help_and_si_units_match_its_name():
    for cls in ALL:
        for d in declared(cls):
            assert d.setting.help, f"{cls.__name__}.{d.name} has no help"
            for suffix, unit in UNIT_SUFFIXES.items():
                if d.name.endswith(suffix):
                    assert d.setting.unit == unit, f"{cls.__name__}.{d.name}: unit {d.setting.unit!r}, not {unit}"
            assert not d.name.endswith(("_mm", "_ms", "_deg")), f"{d.name}: not an SI unit"
            if d.optional and d.setting.ros:  # None is 0 / "" on the ROS side: 0 must not be a value of its own
                assert d.type is str or (d.setting.low is not None and d.setting.low >= 1), d.name


def test_cli_flags_are_generated_from_the_declaration():
    train = _train_parser()
    flags = {opt: action for action in train._actions for opt in action.option_strings}
    for cls in (TrainConfig, RunOptions):
        for d in declared(cls):
            if d.flag is None:
                continue
            action = flags[d.flag]
            assert action.dest == d.name and d.setting.help.split(" (")[0][:30] in action.help
            if d.setting.unit:
                assert f"[{d.setting.unit}]" in action.help
    assert flags["--bag-split-mb"] is flags["--record-split-mb"]  # the old spelling still works
    args = train.parse_args(["--out", "x", "--steps", "50", "--no-buffer", "--threads", "2", "--fault-backoff-s",
                             "0.5"])
    assert given_settings(args, TrainConfig) == {"steps": 50, "save_buffer": False, "num_threads": 2,
                                                 "fault_backoff_s": 0.5}
    assert given_settings(args, RunOptions) == {"out": "x"}


def test_the_learner_declares_exactly_the_ros_settings_with_their_descriptions(ros_node):
    node = ros_node()
    options, given, env_cfg = read_parameters(node)
    expected = {d.name: d for cls in ALL for d in declared(cls) if d.setting.ros}
    declared_here = set(node._parameters) - {"use_sim_time", "start_type_description_service"}
    assert declared_here == set(expected)
    for name, d in expected.items():
        descriptor = node.describe_parameter(name)
        assert descriptor.description == d.describe()
        assert node.get_parameter(name).value == d.ros_default
    # the robot's own defaults, and "unset" as 0 / "" back to None
    assert node.get_parameter("checkpoint_every").value == 1000 and TrainConfig().checkpoint_every == 10_000
    assert options.batch_size is None and options.record_bag is None and options.out == "runs/robot"
    assert "seed_steps" not in given and "image_size" not in given and given["checkpoint_every"] == 1000
    assert env_cfg == ReacherEnvConfig()


def test_ros_and_cli_resolve_a_preset_to_the_same_train_config(ros_node):
    node = ros_node(agent="eff-rainbow", steps=30, seed_steps=0, fault_backoff_s=1)  # an int where a float is
    options, given, _ = read_parameters(node)
    assert given["seed_steps"] == 0 and given["fault_backoff_s"] == 1.0
    preset = load_agent_config(options.agent)
    ros = train_config_for({k: given[k] for k in ("steps", "seed_steps")}, preset)
    args = _train_parser().parse_args(["--out", "x", "--agent", "eff-rainbow", "--steps", "30", "--seed-steps", "0"])
    cli = train_config_for(given_settings(args, TrainConfig), preset)
    assert ros == cli and cli.seed_steps == 0
    # not given anywhere: the preset's learn start (1600)
    assert train_config_for({}, preset).seed_steps == 1600 == preset.seed_steps


@pytest.mark.parametrize("params, message", [
    ({"steps": -5}, "learner: parameter steps must be >= 1, got -5"),
    ({"fault_backoff_s": 5000.0}, "learner: parameter fault_backoff_s must be in [0, 3600] (s), got 5000.0"),
    ({"mode": "fast"}, "learner: parameter mode must be one of sync, async, got 'fast'"),
    ({"max_step_m": 0.5}, "learner: parameter max_step_m must be in (0, 0.05] (m), got 0.5"),
    ({"batch_size": 1}, "learner: parameter batch_size must be >= 2, got 1"),
    ({"step_timeout_s": "soon"}, "learner: parameter step_timeout_s must be a float"),
])
def test_bad_ros_values_are_one_line_errors_naming_the_parameter(ros_node, params, message):
    with pytest.raises(ValueError) as err:
        read_parameters(ros_node(**params))
    assert str(err.value).startswith(message) and "\n" not in str(err.value)


def test_bad_values_in_code_are_config_errors():
    with pytest.raises(ConfigError, match=r"train option fault_retries \(--fault-retries\) must be >= 0, got -1"):
        TrainConfig(fault_retries=-1)
    with pytest.raises(ConfigError, match=r"run option mode \(--mode\) must be one of sync, async"):
        RunOptions(mode="fast")
    with pytest.raises(ValueError, match="reacher env option step_period_s must be >= 0"):
        ReacherEnvConfig(step_period_s=-1.0)


def test_the_readme_table_is_the_generated_one():
    from pathlib import Path

    from sslrl.setting_flags import readme_section

    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    assert readme_section() in readme, "run `python -m sslrl.setting_flags README.md` to regenerate the table"
