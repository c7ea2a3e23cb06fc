"""The ELo search spaces (paper, sec:implementelo) and how a particle becomes an agent preset.

A particle is a point of the unit cube ``[0, 1]^(2 + N)``, laid out as the authors' server lays it out:
``[m1, m2, w_1 .. w_N]``. Decoding clips to [0, 1], maps each magnitude to an integer in [84, 116] with
``int()`` (as the authors' code does, so the v2 initial magnitudes 1/16 .. 1 decode to exactly 86, 88, 92,
100, 116) and each weight linearly to [0, 10] (ELo-SAC) or to log10 w in [-4, 4] (v2, v3; -4 is "off").
m1 is the online (RL) crop, ``rl_aug.magnitude``; m2 the target (SSL) crop, ``ssl_aug.magnitude``, as the
paper labels them. (The authors' servers store the SSL crop first, ``[aug, rl_aug, ...]``; the initial particles
set both to the same value and PSO treats every coordinate alike, so only the labels differ.)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

MAGNITUDES = (84, 116)
WEIGHT_RANGES = {"linear": (0.0, 10.0), "log10": (-4.0, 4.0)}
V2_MAGNITUDES = (86, 88, 92, 100, 116)
"""The v2/v3 initial magnitudes (m1 = m2 = t)."""
ELO_SAC_INIT_MAGNITUDE = 88


@dataclass(frozen=True)
class SearchVariant:
    """One of the paper's searches; every field can be overridden from the command line."""

    name: str
    losses: tuple[str, ...]
    weight_scale: str
    init: str
    """one-hot: the first N particles are the single losses at weight 1, m1 = m2 = 88 (ELo-SAC);
    product: the first 5 x N particles are the Cartesian product of V2_MAGNITUDES and the one-hot weights."""
    envs: tuple[str, ...]
    seeds: int
    batch_size: int
    generations: int
    normalise: bool
    """Divide each env's score by the suite's reference score (DrQ at 100k) before averaging (v3)."""
    suite: str = "dmc6"
    base: str = "sac-aug-100"
    popsize: int = 50
    description: str = ""
    pooling: str = "iqm"
    """How one env's returns become its score: iqm (trim_mean 0.25) or mean, over all seeds x evaluation episodes
    pooled, as the authors' servers compute it (v2: trim_mean; v3: np.mean, its trim_mean line commented out)."""
    loss_params: tuple[tuple[str, tuple[tuple[str, int], ...]], ...] = ()
    """Per-loss head settings every particle's preset carries (the authors' ELo code: RotationCLS hidden 50,
    Predict-FR action embedding 256)."""


DMC6 = ("dmc:ball_in_cup-catch", "dmc:cartpole-swingup", "dmc:cheetah-run", "dmc:finger-spin",
        "dmc:reacher-easy", "dmc:walker-walk")
V2_LOSSES = ("curl", "dino", "predict-fr-balanced", "extract-ar-balanced", "ae", "rotation-cls")
ELO_CODE_HEADS = (("rotation-cls", (("hidden_dim", 50),)), ("predict-fr-balanced", (("embed_dim", 256),)))
ELO_CODE_BASE = "_elo-sac-code"
"""The authors' ELo-SAC code as a preset base: 116 px render and per-batch crops (config/agents/)."""
VARIANTS: dict[str, SearchVariant] = {
    "elo-sac": SearchVariant("elo-sac", ("curl", "byol", "predict-fr", "extract-ar", "ae", "rotation-cls"),
                             "linear", "one-hot", ("dmc:cheetah-run",), seeds=5, batch_size=128, generations=15,
                             normalise=False, description="ELo-SAC: linear weights in [0, 10], cheetah-run"),
    "elo-sac-v2": SearchVariant("elo-sac-v2", V2_LOSSES, "log10", "product", ("dmc:cheetah-run",), seeds=5,
                                batch_size=128, generations=45, normalise=False, base=ELO_CODE_BASE,
                                pooling="iqm", loss_params=ELO_CODE_HEADS,
                                description="ELo-SACv2: log10 weights in [-4, 4], cheetah-run"),
    "elo-sac-v3": SearchVariant("elo-sac-v3", V2_LOSSES, "log10", "product", DMC6, seeds=3, batch_size=64,
                                generations=25, normalise=True, base=ELO_CODE_BASE, pooling="mean",
                                loss_params=ELO_CODE_HEADS,
                                description="ELo-SACv3: log10 weights, six tasks normalised by DrQ"),
}


@dataclass(frozen=True)
class Particle:
    """A decoded point: the two crop magnitudes and one weight per loss (in the variant's scale)."""

    m1: int
    m2: int
    weights: tuple[float, ...]


@dataclass(frozen=True)
class SearchSpace:
    losses: tuple[str, ...]
    weight_scale: str
    magnitudes: tuple[int, int] = MAGNITUDES
    weight_range: tuple[float, float] = field(default=(0.0, 0.0))

    def __post_init__(self) -> None:
        if self.weight_scale not in WEIGHT_RANGES:
            raise ValueError(f"weight scale must be linear or log10, got {self.weight_scale!r}")
        if self.weight_range == (0.0, 0.0):
            object.__setattr__(self, "weight_range", WEIGHT_RANGES[self.weight_scale])

    @property
    def dim(self) -> int:
        return 2 + len(self.losses)

    def decode(self, x: np.ndarray) -> Particle:
        u = np.clip(np.asarray(x, dtype=float), 0.0, 1.0)
        if u.shape != (self.dim,):
            raise ValueError(f"a particle of this space has {self.dim} coordinates, got shape {u.shape}")
        lo, hi = self.magnitudes
        # int() like the authors' decoding; the epsilon keeps exact grid points (2/32 -> 86) from rounding down.
        m1, m2 = (int(lo + v * (hi - lo) + 1e-9) for v in u[:2])
        wlo, whi = self.weight_range
        weights = tuple(round(float(wlo + v * (whi - wlo)), 4) for v in u[2:])
        return Particle(m1, m2, weights)

    def encode_magnitude(self, m: float) -> float:
        lo, hi = self.magnitudes
        return (m - lo) / (hi - lo)

    def encode_weight(self, w: float) -> float:
        """A plain weight (1.0, 0.0) -> unit coordinate; weight 0 is 0 in linear and the "off" end in log10."""
        wlo, whi = self.weight_range
        value = w if self.weight_scale == "linear" else (np.log10(w) if w > 0 else wlo)
        return float((value - wlo) / (whi - wlo))


def initial_positions(space: SearchSpace, init: str) -> np.ndarray:
    """The particles the paper fixes before the search (the rest of the swarm starts uniformly at random)."""
    n = len(space.losses)
    one_hot = np.full((n, n), space.encode_weight(0.0))
    np.fill_diagonal(one_hot, space.encode_weight(1.0))
    if init == "one-hot":
        mags = [ELO_SAC_INIT_MAGNITUDE]
    elif init == "product":
        mags = list(V2_MAGNITUDES)
    else:
        raise ValueError(f"unknown initialisation {init!r}; known: one-hot, product")
    rows = [np.concatenate([[space.encode_magnitude(m)] * 2, w]) for m in mags for w in one_hot]
    return np.array(rows)


SEARCHED_FIELDS = ("rl_aug.magnitude", "ssl_aug.magnitude", "rl_aug.kind", "ssl_aug.kind", "ssl",
                   "ssl_weight_scale")
"""Agent fields every particle sets itself: an override of them would silently replace the searched values."""


def searched_overrides(agent_overrides: dict[str, Any]) -> list[str]:
    """The SEARCHED_FIELDS that an agent override mapping (a suite's agent block, --set) would replace."""
    hits = []
    for name in SEARCHED_FIELDS:
        head, _, leaf = name.partition(".")
        value = agent_overrides.get(head)
        if (leaf and isinstance(value, dict) and leaf in value) or (not leaf and head in agent_overrides):
            hits.append(name)
    return hits


def preset(space: SearchSpace, particle: Particle, base: str, description: str,
           loss_params: dict[str, dict[str, Any]] | None = None, render_size: int | None = None) -> dict[str, Any]:
    """The agent preset of a particle, in the layout of config/agents/elo-sac*.yaml; ``render_size`` is the frame
    size the search trained it at, so `sslrl train --agent` on the preset renders the same."""
    loss_params = loss_params or {}
    data: dict[str, Any] = {"inherit": base, "description": description}
    if render_size is not None:
        data["render_size"] = render_size
    data.update({
        "rl_aug": {"kind": "crop", "magnitude": particle.m1},
        "ssl_aug": {"kind": "crop", "magnitude": particle.m2},
        "ssl_weight_scale": space.weight_scale,
        "ssl": [{"name": name, "weight": w, **({"params": dict(loss_params[name])} if name in loss_params else {})}
                for name, w in zip(space.losses, particle.weights, strict=True)]})
    return data


def write_preset(path: str | Path, data: dict[str, Any], comment: str = "") -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    header = "".join(f"# {line}\n" for line in comment.splitlines())
    path.write_text(header + yaml.safe_dump(data, sort_keys=False, default_flow_style=None))
    return path
