"""A run as its user states it: the preset, the run directory, the run-level options, and how the preset's own
render size, seed steps and crops combine with what was given.

``sslrl train`` (``sslrl.cli``), the learner node (``ros_nodes.learner_node``) and the grid (``sslrl bench``) all
go through ``train_config_for`` and ``agent_for_run``, so a preset runs the same everywhere.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from sslrl_core.config import AgentConfig, ConfigError, TrainConfig, from_dict, load_agent_config
from sslrl_core.settings import SettingError, check_settings, setting


@dataclass
class RunOptions:
    """Run settings outside TrainConfig: which preset, where, what to override in it, what to record."""

    agent: str = setting("sac-aug-100", help="preset name (see `sslrl agents`) or a YAML file")
    out: str | None = setting(None, help="run directory (config, logs, checkpoints, replay); resumed when it holds "
                                         "a checkpoint (the CLI asks for --resume)",
                              cli_required=True, ros_default="runs/robot")
    batch_size: int | None = setting(None, help="batch size of every update", low=2, unset="the preset's")
    hidden_dim: int | None = setting(None, help="MLP width (smaller for smoke runs)", low=1, unset="the preset's")
    crop_size: int | None = setting(None, help="encoder input side after augmentation, both views", unit="px",
                                    low=1, unset="the preset's")
    crop_magnitude: int | None = setting(None, help="centre window of the random crop, both views", unit="px",
                                         low=1, unset="the preset's (e.g. 88 / 89 for elo-sac-v3), clamped to "
                                                      "the frame")
    record_bag: str | None = setting(None, help="record every transition to this rosbag2 MCAP bag (a new path; a "
                                                "resumed learner records into PATH.from-<env step>)",
                                     unset="no recording")
    record_split_mb: float = setting(0.0, help="split the recording into files of this size on disk (0: one file)",
                                     unit="MB", low=0, aliases=("--bag-split-mb",))
    mode: str = setting("sync", help="sync: one update per env step, as the paper; async: updates in another "
                                     "process", choices=("sync", "async"))
    max_updates_per_step: float = setting(1.0, help="async: bound on updates per env step", unit="updates", low=0,
                                          low_open=True)

    def __post_init__(self) -> None:
        try:
            check_settings(self, "run option")
        except SettingError as exc:
            raise ConfigError(str(exc)) from None


def agent_for_run(options: RunOptions, image_size: int | None,
                  extra: dict[str, Any] | None = None) -> tuple[AgentConfig, list[str]]:
    """The preset with the run's overrides (``extra``: ``--set`` fields) and notes for the log.

    Crops stay the preset's unless ``crop_size`` / ``crop_magnitude`` are given; a preset's crop window larger
    than a smaller render (a smoke run at 48 px) is clamped to the frame, with a note."""
    overrides: dict[str, Any] = dict(extra or {})
    for name in ("batch_size", "hidden_dim"):
        if getattr(options, name) is not None:
            overrides[name] = getattr(options, name)
    preset = load_agent_config(options.agent, overrides)
    frame = image_size or preset.render_size
    notes = []
    views: dict[str, Any] = {}
    for name in ("rl_aug", "ssl_aug"):
        view = getattr(preset, name)
        view_override: dict[str, Any] = {}
        if options.crop_size is not None:
            view_override["out_size"] = options.crop_size
        if options.crop_magnitude is not None:
            view_override["magnitude"] = options.crop_magnitude
        elif frame and view.kind in ("crop", "translate") and view.magnitude is not None and view.magnitude > frame:
            view_override["magnitude"] = frame
            notes.append(f"{name}: the preset's crop window {view.magnitude} exceeds the {frame} px frames; "
                         f"clamped to {frame}")
        if view_override:
            views[name] = {**overrides.get(name, {}), **view_override}
    if not views:
        return preset, notes
    return load_agent_config(options.agent, {**overrides, **views}), notes


def train_config_for(given: dict[str, Any], agent: AgentConfig | dict[str, Any],
                     fallback_image_size: int | None = None) -> TrainConfig:
    """TrainConfig from the settings a user gave, the rest from the preset (its render size and seed steps) and
    then TrainConfig's defaults. ``fallback_image_size``: the frame side when neither sets one (the robot's)."""
    preset = agent if isinstance(agent, dict) else {"render_size": agent.render_size, "seed_steps": agent.seed_steps}
    values = dict(given)
    if values.get("image_size") is None:  # a preset owns its render size (ELo-SACv3 116, DrQ 84)
        values["image_size"] = preset.get("render_size") or fallback_image_size
    if "seed_steps" not in values and preset.get("seed_steps") is not None:  # eff-rainbow: 1600
        values["seed_steps"] = preset["seed_steps"]
    return from_dict(TrainConfig, values, "train")
