"""Typed configuration: dataclasses filled from YAML presets that inherit from each other.

A preset is data. ``config/agents/NAME.yaml`` may name a parent with ``inherit: OTHER``; the child's keys
override the parent's, recursively for mappings. Unknown keys are errors, so a typo never silently
falls back to a default.
"""

from __future__ import annotations

import dataclasses
import re
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from sslrl_core.settings import SettingError, check_settings, setting

CONFIG_ROOT = Path(__file__).resolve().parent.parent / "config"
AGENTS_DIR = CONFIG_ROOT / "agents"


class ConfigError(ValueError):
    """A preset or override that cannot be turned into a valid configuration."""


@dataclass
class AugmentConfig:
    """One image view: how a stored frame (render size) becomes the encoder's input."""

    kind: str = "crop"
    """none: centre crop to ``out_size``; crop: centre crop to ``magnitude`` then random crop to
    ``out_size`` (m = 84 means no augmentation); shift: DrQ's replicate-pad by ``pad`` and random crop back;
    translate: RAD's paste of the centre ``magnitude`` patch into a zero canvas of ``out_size``."""
    magnitude: int | None = 100
    """Centre-crop size before the random crop (the paper's m; the ELo search range is 84..116).
    None means the whole stored frame."""
    out_size: int = 84
    """Encoder input size (crop, none, shift) or canvas size (translate)."""
    pad: int = 4
    """Padding of the random shift (DrQ)."""
    per_batch: bool = False
    """One random offset for the whole batch (torchvision's RandomCrop on a (B, C, H, W) tensor, as the authors'
    ELo-SAC code crops, and m1/m2 were searched under it); false: one offset per sample (CURL, DrQ, RAD)."""
    centre: str = "floor"
    """Where a crop's ``magnitude`` window sits. floor: the centre window of the stored frame, offset
    (size - m) // 2 (CURL's and DrQ's centre crop). elo-buffer: the authors' ELo-SAC code, whose replay buffer first
    centre-crops every frame to S = the larger magnitude of the two views (offset floored), then torchvision's
    CenterCrop(m) rounds (S - m) / 2 half to even: with m1 = 89 and m2 = 88 from 116 px the RL window starts at
    13 where floor puts it at 14. Only the crop kind reads it."""


@dataclass
class EncoderConfig:
    """The pixel encoder of the paper (DMControl table) and its ablation variants."""

    arch: str = "conv"
    """conv: 4 conv layers; resnet: the last two conv layers replaced by a residual block of the same width."""
    num_layers: int = 4
    num_filters: int = 32
    feature_dim: int = 50
    tanh: bool = False
    """Tanh after the LayerNorm (DrQ, SAC+AE use it; the paper's default does not)."""
    extra_layers: int = 0
    """Extra Linear+ReLU layers appended after the encoder (encoder-architecture ablation)."""
    extra_dim: int = 128
    conv_init: str = "delta-orthogonal"
    """delta-orthogonal: zero kernels with an orthogonal centre tap (CURL, SAC+AE, the ELo code); orthogonal: the
    whole kernel orthogonal with ReLU gain (the official DrQ's weight_init)."""


@dataclass
class SSLLossConfig:
    """One self-supervised loss in the weighted combination."""

    name: str
    weight: float = 1.0
    params: dict[str, Any] = field(default_factory=dict)


@dataclass
class RainbowConfig:
    """Data-efficient Rainbow for Atari (paper, Table tab:hyatari; the authors' elo-rainbow code where it is silent).

    Rainbow also reads these AgentConfig fields: ``batch_size`` (32 in the presets), ``discount`` (0.99),
    ``drq_k``/``drq_m`` (DrQ*), ``ssl`` and ``ssl_weight_scale``. It ignores the SAC-only fields.
    """

    atoms: int = 51
    """Support size of the return distribution (C51)."""
    v_min: float = -10.0
    """Lowest atom of the support."""
    v_max: float = 10.0
    """Highest atom of the support."""
    n_step: int = 20
    """Multi-step return length: 20 in curl_rainbow/elo-rainbow and Data-Efficient Rainbow; the paper's table is
    silent. SSL losses see s_{t+n} as the next state and the n-step return as the reward, as the authors' code."""
    priority_exponent: float = 0.5
    """omega: sampling probability is proportional to priority^omega."""
    priority_weight: float = 0.4
    """beta at the first update; annealed linearly to 1."""
    priority_weight_steps: int = 98_400
    """Updates over which beta reaches 1 (the authors anneal over T_max - learn_start = 100k - 1600 steps)."""
    target_update: int = 2000
    """Updates between hard copies of the online network into the target network."""
    noisy_std: float = 0.1
    """sigma_0 of the factorised noisy layers."""
    hidden_dim: int = 256
    """Hidden units of the value and advantage streams."""
    lr: float = 1e-4
    """Adam learning rate of the one optimiser (online network and SSL heads); betas (0.9, 0.999)."""
    adam_eps: float = 1.5e-4
    """Adam epsilon (Data-Efficient Rainbow)."""
    max_grad_norm: float = 10.0
    """Gradient-norm clip of the combined loss."""
    reward_clip: float = 1.0
    """Rewards are clipped to [-reward_clip, reward_clip] in the update; 0 disables clipping."""
    replay_frequency: int = 1
    """Agent steps per update (and per noise resample of the online network)."""
    momentum_tau: float = 0.001
    """EMA rate of the momentum encoder and momentum SSL heads: the paper's text says 0.001 for Rainbow and the
    authors' code uses m = 0.999; the table's 0.05 is the SAC value."""
    rl_augment: bool = False
    """The Rainbow loss reads augmented views (Rainbow-Aug, DrQ*); Eff.-Rainbow reads the original frames."""
    aug_crop: int = 80
    """Augmentation: random crop to this size, replication pad by ``aug_pad``, random crop back to the frame size."""
    aug_pad: int = 4
    """Replication padding of the augmentation (80 + 2 * 4 = 88)."""
    aug_per_sample: bool = True
    """Per-sample crop offsets (CURL's Atari augmentation); false: one offset per batch, as elo-rainbow's code."""
    ssl_coeff: float | None = None
    """Scale of the weighted SSL sum in the loss. None: the authors' per-game value (curl_rainbow's rule, kept in
    elo-rainbow): 0.01 on pong, boxing, private_eye and freeway, 1 on every other game (``rainbow_for_env``, where
    the game is known); a number: that value on every game."""
    eval_epsilon: float = 0.001
    """epsilon-greedy exploration of the evaluation policy (noise off), as curl_rainbow's test."""
    uniform_seed_actions: bool = False
    """false: the noisy network acts from the first step, learning starts after the seed steps (data-efficient
    Rainbow, Kaixhin's and the authors' loop); true: uniform random actions during the seed steps (the SAC way)."""


@dataclass
class AgentConfig:
    """SAC (+ augmentation + weighted SSL losses). Defaults are the paper's DMControl table and the authors' code."""

    name: str = "sac-aug-100"
    description: str = ""
    algo: str = "sac"
    encoder: EncoderConfig = field(default_factory=EncoderConfig)
    rl_aug: AugmentConfig = field(default_factory=AugmentConfig)
    """View used for the SAC update (s_a, s_a' of Algorithm 1)."""
    ssl_aug: AugmentConfig = field(default_factory=AugmentConfig)
    """View used by the SSL losses (s_p, s_p' of Algorithm 1)."""
    hidden_dim: int = 1024
    discount: float = 0.99
    init_temperature: float = 0.1
    alpha_lr: float = 1e-4
    alpha_beta: float = 0.5
    actor_lr: float = 1e-3
    actor_beta: float = 0.9
    actor_log_std_min: float = -10.0
    actor_log_std_max: float = 2.0
    actor_update_freq: int = 2
    critic_lr: float = 1e-3
    critic_beta: float = 0.9
    critic_tau: float = 0.01
    encoder_tau: float = 0.05
    critic_target_update_freq: int = 2
    batch_size: int = 512
    drq_k: int = 1
    """DrQ: number of augmented next observations averaged in the target."""
    drq_m: int = 1
    """DrQ: number of augmented observations averaged in the Q loss."""
    drq_q_loss: str = "mean"
    """How the Q loss combines its M views: mean (the MSE over all M copies) or sum (the official DrQ adds one
    MSE per view, so M = 2 doubles the critic's gradient)."""
    seed_steps: int | None = None
    """Agent steps before the first update this preset was run with (eff-rainbow: the paper's learn start 1600);
    the train option seed_steps overrides it; None: the train default (1000, the authors' init_steps)."""
    render_size: int | None = None
    """Side of the stored frames this preset was run with (116 for the authors' ELo-SAC scripts, 84 for the
    official DrQ); the train option image_size overrides it; None: the env family's own (100 DMControl and twin,
    84 Atari)."""
    ssl: list[SSLLossConfig] = field(default_factory=list)
    ssl_weight_scale: str = "linear"
    """linear: weights as given (>= 0); log10: weight = 10**x, and x <= -4 switches the loss off."""
    ssl_lr: float = 1e-3
    ssl_beta: float = 0.9
    ssl_encoder_steps: int = 1
    """Adam steps the online encoder takes on the SSL loss per update. 1: the encoder is in one SSL optimiser
    (the authors' ELo code, which every SSL preset follows). 2: the original CURL code, whose encoder sits in both
    its encoder_optimizer and its cpc_optimizer, both stepped on the same CURL gradient (CURL issues #20, #28)."""
    separation: str = "A"
    """A: SSL heads read the encoder output; B: the SSL branch splits after the conv layers."""
    rainbow: RainbowConfig = field(default_factory=RainbowConfig)
    """Rainbow hyperparameters (``algo: rainbow``)."""


@dataclass
class TrainConfig:
    """One training run. Step counts are environment steps (frames after action repeat) unless named agent steps.

    Every field is a run setting (``sslrl_core.settings``): the ``sslrl train`` flags, the learner node's ROS
    parameters and the checks on construction are generated from these declarations."""

    env: str = setting("dmc:cheetah-run", help="FAMILY:TASK, e.g. dmc:cheetah-run or twin:reacher", ros=False)
    seed: int = setting(0, help="seed of the env, the networks and the replay sampling", low=0)
    steps: int = setting(100_000, help="environment steps (frames after action repeat)", unit="env steps", low=1)
    seed_steps: int = setting(1000, help="agent steps of uniform random actions before the first update (the "
                                         "authors' init_steps); not given: the preset's seed_steps, else 1000",
                              unit="agent steps", low=0)
    replay_capacity: int = setting(100_000, help="transitions the replay buffer holds", unit="transitions", low=1)
    image_size: int | None = setting(None, help="render size of every stored frame", unit="px", low=1,
                                     unset="the preset's render_size, else the env's (100 DMControl, twin and "
                                           "robot, 84 Atari)")
    frame_stack: int | None = setting(None, help="frames stacked per observation", low=1, ros=False,
                                      unset="the env's (3 DMControl, 4 Atari, 1 robot)")
    action_repeat: int | None = setting(None, help="env steps per agent action", low=1, ros=False,
                                        unset="the env's (per DMControl task, 4 Atari, 1 robot)")
    fast_render: bool = setting(False, help="cheap shadows, no MSAA: ~3x faster CPU renders", ros=False)
    env_kwargs: dict[str, Any] = setting(default_factory=dict, flag=None, ros=False,
                                         help="extra keyword arguments of the env family's make_env (--env-arg "
                                              "KEY=VALUE, e.g. time_limit for DMControl)")
    eval_every: int = setting(10_000, help="environment steps between evaluations (0: only at the end)",
                              unit="env steps", low=0)
    first_eval: int = setting(0, help="environment step of the first evaluation, the later ones every eval_every "
                                      "after it (0: at eval_every); set it past the seed steps to evaluate only "
                                      "policies that were updated", unit="env steps", low=0)
    eval_episodes: int = setting(10, help="episodes per evaluation", unit="episodes", low=1)
    checkpoint_every: int = setting(10_000, help="environment steps between checkpoints (taken at episode ends)",
                                    unit="env steps", low=1, ros_default=1000)
    checkpoint_every_s: float = setting(600.0, help="also checkpoint at the first episode end this long after the "
                                                    "last checkpoint (0: only by step count), so that a kill -9 or a "
                                                    "power cut loses at most this much", unit="s", low=0)
    log_every: int = setting(1000, help="environment steps between progress lines", unit="env steps", low=1)
    device: str = setting("auto", help="auto (CUDA when available), cpu, cuda, cuda:1, ...")
    num_threads: int | None = setting(None, help="torch CPU threads", low=1, flag="--threads", ros_default=1,
                                      unset="torch's default (the CPU's cores)")
    deterministic: bool = setting(False, help="reproducible seed for seed: torch's deterministic algorithms, cuDNN "
                                              "deterministic, a fixed thread count (--threads, else 1) and every "
                                              "generator seeded, so two runs with one seed give identical logs; "
                                              "needs --mode sync (sslrl_core.determinism)")
    save_buffer: bool = setting(True, help="save the replay buffer with checkpoints (without it a resume refills "
                                           "an empty buffer with seed_steps new random steps before updating: not "
                                           "exact)", flag="--no-buffer")
    init_encoder: str | None = setting(None, help="start from a pre-trained encoder file (sslrl pretrain encoder)",
                                       unset="a fresh encoder")
    fault_retries: int = setting(5, help="environment faults in a row (a failed reset, a timeout, a lost link) the "
                                         "run rides through, each cutting its episode, checkpointing and retrying "
                                         "after a backoff, before it stops", unit="faults", low=0)
    fault_backoff_s: float = setting(2.0, help="wait before the first retry after a fault, doubled for each "
                                               "further fault in a row (at most 60 s)", unit="s", low=0, high=3600)

    def __post_init__(self) -> None:
        validate_train_config(self)


def saved_train_fields(data: dict[str, Any], drop_unknown: bool = True) -> dict[str, Any]:
    """A saved run's train section as TrainConfig takes it today: old spellings of "unset" (num_threads 0) read
    as None, and (``drop_unknown``) keys that this version no longer has dropped."""
    known = {f.name for f in dataclasses.fields(TrainConfig)}
    out = {k: v for k, v in data.items() if k in known or not drop_unknown}
    if out.get("num_threads") == 0:
        out["num_threads"] = None
    return out


def validate_train_config(cfg: TrainConfig) -> None:
    """One-line ConfigError naming the field (and its flag) for any value a run cannot use."""
    try:
        check_settings(cfg, "train option")
    except SettingError as exc:
        raise ConfigError(str(exc)) from None


# Bounds of AgentConfig fields that validate_agent_config leaves open: (lowest, highest, lowest excluded).
AGENT_BOUNDS: dict[str, tuple[float, float, bool]] = {
    **{name: (0, float("inf"), True) for name in (
        "hidden_dim", "actor_update_freq", "critic_target_update_freq", "encoder.num_layers", "encoder.num_filters",
        "encoder.feature_dim", "encoder.extra_dim", "rl_aug.out_size", "ssl_aug.out_size", "init_temperature",
        "alpha_lr", "actor_lr", "critic_lr", "ssl_lr")},
    **{name: (0, float("inf"), False) for name in ("encoder.extra_layers", "rl_aug.pad", "ssl_aug.pad")},
    **{name: (0, 1, True) for name in ("critic_tau", "encoder_tau")},
    **{name: (0, 1, False) for name in ("discount", "alpha_beta", "actor_beta", "critic_beta", "ssl_beta")},
}


def validate_agent_bounds(cfg: Any) -> None:
    """One-line ConfigError for an AgentConfig size, rate or coefficient out of its range (e.g. hidden_dim=-3)."""
    for name, (lowest, highest, open_low) in AGENT_BOUNDS.items():
        value: Any = cfg
        for part in name.split("."):
            value = getattr(value, part)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"agent.{name} must be a number, got {value!r}")
        if (value <= lowest if open_low else value < lowest) or value > highest:
            low = "(" if open_low else "["
            raise ConfigError(f"agent.{name} must be in {low}{lowest:g}, {highest:g}], got {value}")


def from_dict(cls: type, data: dict[str, Any], where: str = "") -> Any:
    """Build dataclass ``cls`` from a mapping, recursively; unknown keys raise ConfigError."""
    if not isinstance(data, dict):
        raise ConfigError(f"{where or cls.__name__}: expected a mapping, got {type(data).__name__}")
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ConfigError(f"{where or cls.__name__}: unknown key(s) {unknown}; known: {sorted(names)}")
    kwargs = {}
    for key, value in data.items():
        kwargs[key] = _coerce(hints[key], value, f"{where}.{key}".lstrip("."))
    try:
        return cls(**kwargs)
    except TypeError as exc:
        raise ConfigError(f"{where or cls.__name__}: {exc}") from exc


_YAML11_FLOAT = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+")


def _coerce(tp: Any, value: Any, where: str) -> Any:
    origin = typing.get_origin(tp)
    if dataclasses.is_dataclass(tp):
        return from_dict(tp, value, where)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(tp)
        if value is None and type(None) in args:
            return None
        non_none = [a for a in args if a is not type(None)]
        return _coerce(non_none[0], value, where)
    if origin is list:
        (item,) = typing.get_args(tp)
        if not isinstance(value, list):
            raise ConfigError(f"{where}: expected a list")
        return [_coerce(item, v, f"{where}[{i}]") for i, v in enumerate(value)]
    if origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(f"{where}: expected a mapping")
        return dict(value)
    if tp is float and isinstance(value, int | float) and not isinstance(value, bool):
        return float(value)
    if tp is float and isinstance(value, str) and _YAML11_FLOAT.fullmatch(value.strip()):
        return float(value)  # "1e-3": YAML 1.1 (PyYAML) reads exponents without a dot as strings
    if tp is int and isinstance(value, float) and value.is_integer():
        return int(value)
    if tp in (int, float, str, bool) and not isinstance(value, tp):
        raise ConfigError(f"{where}: expected {tp.__name__}, got {value!r}")
    if tp is int and isinstance(value, bool):
        raise ConfigError(f"{where}: expected int, got {value!r}")
    return value


def to_dict(obj: Any) -> Any:
    return dataclasses.asdict(obj)


def deep_merge(base: dict[str, Any], override: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = deep_merge(out[key], value)
        else:
            out[key] = value
    return out


def available_agents(agents_dir: Path = AGENTS_DIR) -> list[str]:
    return sorted(p.stem for p in agents_dir.glob("*.yaml") if not p.stem.startswith("_"))


def _load_preset_dict(name: str, agents_dir: Path, chain: tuple[str, ...] = ()) -> dict[str, Any]:
    path = agents_dir / f"{name}.yaml"
    if not path.is_file():
        known = ", ".join(available_agents(agents_dir))
        raise ConfigError(f"unknown agent preset {name!r}; known presets: {known} (or a path to a YAML file)")
    if name in chain:
        raise ConfigError(f"preset inheritance loop: {' -> '.join(chain + (name,))}")
    data = yaml.safe_load(path.read_text()) or {}
    parent = data.pop("inherit", None)
    if parent is not None:
        data = deep_merge(_load_preset_dict(parent, agents_dir, chain + (name,)), data)
    return data


def load_agent_config(name_or_path: str, overrides: dict[str, Any] | None = None,
                      agents_dir: Path = AGENTS_DIR) -> AgentConfig:
    """Load a named preset (``config/agents/NAME.yaml``) or a YAML file, apply overrides, validate."""
    path = Path(name_or_path)
    if path.suffix in (".yaml", ".yml") and path.is_file():
        data = yaml.safe_load(path.read_text()) or {}
        parent = data.pop("inherit", None)
        if parent is not None:
            data = deep_merge(_load_preset_dict(parent, agents_dir), data)
        data.setdefault("name", path.stem)
    else:
        data = _load_preset_dict(name_or_path, agents_dir)
        data["name"] = name_or_path
    if overrides:
        data = deep_merge(data, overrides)
    cfg = from_dict(AgentConfig, data, "agent")
    validate_agent_config(cfg)
    return cfg


def validate_agent_config(cfg: AgentConfig) -> None:
    for view_name in ("rl_aug", "ssl_aug"):
        view = getattr(cfg, view_name)
        if view.kind not in ("none", "crop", "shift", "translate"):
            raise ConfigError(f"agent.{view_name}.kind must be none, crop, shift or translate, got {view.kind!r}")
        if view.centre not in ("floor", "elo-buffer"):
            raise ConfigError(f"agent.{view_name}.centre must be floor or elo-buffer, got {view.centre!r}")
        if view.magnitude is not None and view.kind == "crop" and view.magnitude < view.out_size:
            raise ConfigError(f"agent.{view_name}: magnitude {view.magnitude} is smaller than out_size "
                              f"{view.out_size}; a random crop needs magnitude >= out_size")
    if cfg.encoder.arch not in ("conv", "resnet"):
        raise ConfigError(f"agent.encoder.arch must be conv or resnet, got {cfg.encoder.arch!r}")
    if cfg.encoder.arch == "resnet" and cfg.encoder.num_layers < 3:
        raise ConfigError("agent.encoder: the resnet variant needs num_layers >= 3")
    if cfg.ssl_weight_scale not in ("linear", "log10"):
        raise ConfigError(f"agent.ssl_weight_scale must be linear or log10, got {cfg.ssl_weight_scale!r}")
    if cfg.ssl_weight_scale == "linear":
        for loss in cfg.ssl:
            if loss.weight < 0:
                raise ConfigError(f"agent.ssl: loss {loss.name!r} has negative linear weight {loss.weight}; "
                                  "linear weights must be >= 0 (use ssl_weight_scale: log10 for log weights)")
    if cfg.separation not in ("A", "B"):
        raise ConfigError(f"agent.separation must be A or B, got {cfg.separation!r}")
    if cfg.drq_k < 1 or cfg.drq_m < 1:
        raise ConfigError("agent.drq_k and agent.drq_m must be >= 1")
    if cfg.batch_size < 2:
        raise ConfigError("agent.batch_size must be >= 2")
    if cfg.encoder.conv_init not in ("delta-orthogonal", "orthogonal"):
        raise ConfigError("agent.encoder.conv_init must be delta-orthogonal or orthogonal, "
                          f"got {cfg.encoder.conv_init!r}")
    if cfg.drq_q_loss not in ("mean", "sum"):
        raise ConfigError(f"agent.drq_q_loss must be mean or sum, got {cfg.drq_q_loss!r}")
    if cfg.ssl_encoder_steps not in (1, 2):
        raise ConfigError(f"agent.ssl_encoder_steps must be 1 or 2, got {cfg.ssl_encoder_steps}")
    if cfg.seed_steps is not None and cfg.seed_steps < 0:
        raise ConfigError(f"agent.seed_steps must be >= 0 or null, got {cfg.seed_steps}")
    if cfg.render_size is not None and cfg.render_size < 1:
        raise ConfigError(f"agent.render_size must be >= 1 or null, got {cfg.render_size}")
    _validate_rainbow(cfg.rainbow)


def _validate_rainbow(rb: RainbowConfig) -> None:
    for name in ("n_step", "target_update", "replay_frequency", "hidden_dim", "priority_weight_steps", "aug_crop"):
        if getattr(rb, name) < 1:
            raise ConfigError(f"agent.rainbow.{name} must be >= 1, got {getattr(rb, name)}")
    if rb.atoms < 2 or not rb.v_min < rb.v_max:
        raise ConfigError(f"agent.rainbow: need atoms >= 2 and v_min < v_max, got {rb.atoms}, [{rb.v_min}, {rb.v_max}]")
    if not 0.0 <= rb.priority_weight <= 1.0 or rb.priority_exponent < 0:
        raise ConfigError("agent.rainbow: priority_weight must be in [0, 1] and priority_exponent >= 0")
    if not 0.0 < rb.momentum_tau <= 1.0:
        raise ConfigError(f"agent.rainbow.momentum_tau must be in (0, 1], got {rb.momentum_tau}")
    if not 0.0 <= rb.eval_epsilon <= 1.0:
        raise ConfigError(f"agent.rainbow.eval_epsilon must be in [0, 1], got {rb.eval_epsilon}")
    if rb.ssl_coeff is not None and rb.ssl_coeff < 0:
        raise ConfigError(f"agent.rainbow.ssl_coeff must be >= 0 or null, got {rb.ssl_coeff}")
    for name in ("aug_pad", "reward_clip", "noisy_std", "max_grad_norm"):
        if getattr(rb, name) < 0:
            raise ConfigError(f"agent.rainbow.{name} must be >= 0, got {getattr(rb, name)}")
    if rb.lr <= 0 or rb.adam_eps <= 0:
        raise ConfigError("agent.rainbow.lr and agent.rainbow.adam_eps must be > 0")


SMALL_SSL_COEFF_GAMES = ("pong", "boxing", "private_eye", "freeway")
"""Games on which the authors' Rainbow code scales the SSL sum by 0.01 (curl_rainbow's main.py, kept in elo-rainbow)."""


def authors_ssl_coeff(env: str) -> float:
    """The authors' Rainbow SSL coefficient for an env name (``atari:pong`` -> 0.01, any other -> 1)."""
    game = env.split(":", 1)[-1].replace("-", "_").lower()
    return 0.01 if game in SMALL_SSL_COEFF_GAMES else 1.0


def rainbow_for_env(cfg: AgentConfig, env: str) -> AgentConfig:
    """``cfg`` with what depends on the env resolved: a Rainbow ``ssl_coeff`` of None becomes the authors' value
    for that game. Every other config is returned unchanged."""
    if cfg.algo != "rainbow" or cfg.rainbow.ssl_coeff is not None:
        return cfg
    return dataclasses.replace(cfg, rainbow=dataclasses.replace(cfg.rainbow, ssl_coeff=authors_ssl_coeff(env)))


def parse_overrides(items: list[str]) -> dict[str, Any]:
    """``["encoder.tanh=true", "batch_size=64"]`` -> nested dict, values parsed as YAML scalars."""
    out: dict[str, Any] = {}
    for item in items:
        if "=" not in item:
            raise ConfigError(f"override {item!r} is not KEY=VALUE")
        key, raw = item.split("=", 1)
        value = yaml.safe_load(raw)
        node = out
        parts = key.strip().split(".")
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = value
    return out
