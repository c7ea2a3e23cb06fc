"""Benchmark suites: which environments a grid runs and the training protocol every run of it shares.

A suite is data in ``config/suites/NAME.yaml`` (or any YAML file with the same keys)::

    name: dmc6
    envs: [dmc:ball_in_cup-catch, ...]      # in the order of the paper's table columns
    train: {steps: 100000, ...}             # TrainConfig fields shared by every run
    agent: {batch_size: 8}                  # optional AgentConfig overrides for every agent (smoke suites)
    agents: [sac-aug-100, drq]              # optional: the presets `sslrl bench` runs when --agents is not given
    reference_scores: {dmc:cheetah-run: 344} # optional normalisers (the ELo-SACv3 objective)
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from sslrl.envs import split_env_name
from sslrl_core.config import CONFIG_ROOT, ConfigError, TrainConfig

SUITES_DIR = CONFIG_ROOT / "suites"
# Fields a suite may not set: they identify a run and come from the grid itself.
_RUN_IDENTITY = ("env", "seed")


@dataclass
class Suite:
    name: str
    envs: list[str]
    description: str = ""
    train: dict[str, Any] = field(default_factory=dict)
    """TrainConfig overrides shared by every run (steps, eval_every, image_size, ...)."""
    agent: dict[str, Any] = field(default_factory=dict)
    """AgentConfig overrides applied to every agent of the grid (for smoke suites)."""
    reference_scores: dict[str, float] = field(default_factory=dict)
    """Per-env normalisers (DrQ at 100k for dmc6), used by the ELo-SACv3 objective."""
    agents: list[str] = field(default_factory=list)
    """The presets of the figure a suite reproduces (paper-robot's five), run when ``--agents`` is not given."""


def available_suites(suites_dir: Path = SUITES_DIR) -> list[str]:
    return sorted(p.stem for p in suites_dir.glob("*.yaml"))


def load_suite(name_or_path: str, suites_dir: Path = SUITES_DIR) -> Suite:
    """A named suite (``config/suites/NAME.yaml``) or a YAML file; validated against TrainConfig."""
    path = Path(name_or_path)
    if not (path.suffix in (".yaml", ".yml") and path.is_file()):
        path = suites_dir / f"{name_or_path}.yaml"
        if not path.is_file():
            known = ", ".join(available_suites(suites_dir))
            raise ConfigError(f"unknown suite {name_or_path!r}; known suites: {known} (or a path to a YAML file)")
    data = yaml.safe_load(path.read_text()) or {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: a suite must be a mapping")
    data.setdefault("name", path.stem)
    known = {f.name for f in dataclasses.fields(Suite)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ConfigError(f"{path}: unknown suite key(s) {unknown}; known: {sorted(known)}")
    suite = Suite(**data)
    validate_suite(suite, str(path))
    return suite


def validate_suite(suite: Suite, where: str) -> None:
    if not suite.envs:
        raise ConfigError(f"{where}: a suite needs at least one env")
    for env in suite.envs:
        split_env_name(env)  # raises ValueError with the known families
    if len(set(suite.envs)) != len(suite.envs):
        raise ConfigError(f"{where}: duplicate envs in {suite.envs}")
    train_fields = {f.name for f in dataclasses.fields(TrainConfig)}
    bad = sorted(set(suite.train) - train_fields)
    if bad:
        raise ConfigError(f"{where}: unknown train key(s) {bad}; known: {sorted(train_fields)}")
    fixed = sorted(set(suite.train) & set(_RUN_IDENTITY))
    if fixed:
        raise ConfigError(f"{where}: train may not set {fixed}: the grid sets them per run")
    missing = sorted(set(suite.reference_scores) - set(suite.envs))
    if missing:
        raise ConfigError(f"{where}: reference_scores for envs not in the suite: {missing}")
