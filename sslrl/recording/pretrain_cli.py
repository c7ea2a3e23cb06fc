"""``sslrl pretrain ...``: the paper's Pretrain-X, Pretrain-Random-X and Longer-X experiments end to end.

``run CONFIG --out DIR [train options]`` chains the stages, each an ordinary command, so every stage is
resumable and inspectable on its own:

1. collect: ``sslrl train --agent DATA --record-bag DIR/data`` (``data: random`` trains nothing: every step
   is a seed step of uniform random actions), unless ``--bag`` names an existing recording;
2. encoder: ``sslrl pretrain encoder`` on that bag, the SSL losses of ``ssl_agent`` only, -> DIR/encoder.pt;
3. online: ``sslrl train --agent ONLINE --init-encoder DIR/encoder.pt`` -> DIR/online.

Longer-X is one ``sslrl train --agent X`` for ``collect_steps + online_steps``. Options after the config go
to every ``sslrl train`` stage (env, seed, image size, ``--set`` overrides, ...); stages already finished
are skipped when the command is run again.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import asdict
from pathlib import Path


def _train_args(extra: list[str]) -> argparse.Namespace:
    """The passthrough options read as `sslrl train` reads them (one parser, one meaning)."""
    from sslrl.cli import build_parser
    from sslrl.setting_flags import fill_defaults
    from sslrl_core.config import TrainConfig
    from sslrl_core.run_config import RunOptions

    args, unknown = build_parser().parse_known_args(["train", *extra, "--out", "-"])
    if unknown:
        raise ValueError(f"unrecognized train options: {' '.join(unknown)}")
    return fill_defaults(fill_defaults(args, TrainConfig), RunOptions)


def _train(extra: list[str], *stage: str) -> None:
    from sslrl.cli import main

    code = main(["train", *extra, *stage])
    if code > 128:  # stopped by a signal (it checkpointed and said so): the whole pipeline stops the same way
        from sslrl_core.stop import Stopped

        raise Stopped(code - 128)
    if code != 0:
        raise ValueError(f"stage `sslrl train {' '.join(stage)}` failed (exit code {code}); see its error above")


def _action_repeat(args: argparse.Namespace) -> int:
    """The online env's action repeat: the paper matches model updates, i.e. online agent steps."""
    from sslrl.envs import env_factory
    from sslrl_core.config import TrainConfig, parse_overrides

    cfg = TrainConfig(env=args.env, image_size=args.image_size or 100, frame_stack=args.frame_stack,
                      action_repeat=args.action_repeat, fast_render=True, env_kwargs=parse_overrides(args.env_arg))
    env = env_factory(cfg)(0)
    try:
        return int(env.get_wrapper_attr("action_repeat"))
    finally:
        env.close()


def pretrain_stage(bag: str | Path, agent: str, updates: int, out: str | Path, args: argparse.Namespace) -> None:
    """SSL-only encoder training on a recording; writes the encoder file and DIR/pretrain.jsonl."""
    from sslrl.recording.reader import load_bag
    from sslrl_core.config import load_agent_config, parse_overrides
    from sslrl_core.pretrain import pretrain_encoder, save_encoder
    from sslrl_core.workspace import resolve_device

    overrides = parse_overrides(args.set)
    if args.batch_size is not None:
        overrides["batch_size"] = args.batch_size
    agent_cfg = load_agent_config(agent, overrides)
    loaded = load_bag(bag)
    out = Path(out)
    log_path = out.with_suffix(".jsonl")
    with open(log_path, "w") as log_file:
        def log(update: int, metrics: dict[str, float]) -> None:
            log_file.write(json.dumps({"update": update, **metrics}) + "\n")
            log_file.flush()

        trained = pretrain_encoder(agent_cfg, loaded.buffer, updates, seed=args.seed,
                                   device=resolve_device(args.device), progress=not args.quiet, log=log)
    save_encoder(trained, out, {"bag": str(bag), "agent": agent_cfg.name, "updates": updates,
                                "transitions": len(loaded.buffer), "seed": args.seed})


def cmd_pretrain_run(args: argparse.Namespace) -> int:
    from sslrl_core.config import load_agent_config
    from sslrl_core.pretrain import load_pretrain_config

    cfg = load_pretrain_config(args.config)
    train = _train_args(args.extra)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "pretrain_config.json").write_text(json.dumps(asdict(cfg), indent=1))
    if cfg.mode == "longer":
        run = out / "run"
        _train(args.extra, "--agent", cfg.ssl_agent, "--steps", str(cfg.total_env_steps), "--out", str(run),
               *(["--resume"] if (run / "checkpoint.pt").exists() else []))
        return 0

    bag = Path(args.bag) if args.bag else out / "data"
    if not args.bag and not (bag / "metadata.yaml").exists():
        if (out / "collect").exists() or bag.exists():
            raise FileExistsError(f"an earlier collection in {out} was interrupted; delete {out / 'collect'} and "
                                  f"{bag} to collect again (or `sslrl bag recover` the bag and pass --bag)")
        policy = ["--agent", "sac-aug-100", "--seed-steps", str(cfg.collect_steps)] if cfg.data == "random" \
            else ["--agent", cfg.data]
        _train(args.extra, *policy, "--steps", str(cfg.collect_steps), "--out", str(out / "collect"),
               "--record-bag", str(bag))

    encoder = out / "encoder.pt"
    if not encoder.exists():
        updates = cfg.pretrain_updates or max(1, cfg.online_steps // _action_repeat(train))
        pretrain_stage(bag, cfg.ssl_agent, updates, encoder, train)

    # The online agent keeps the pre-trained encoder's architecture (e.g. SAC+AE's tanh).
    encoder_cfg = asdict(load_agent_config(cfg.ssl_agent).encoder)
    sets = [item for key, value in encoder_cfg.items() for item in ("--set", f"encoder.{key}={json.dumps(value)}")]
    online = out / "online"
    _train(args.extra, *sets, "--agent", cfg.online_agent, "--steps", str(cfg.online_steps), "--out", str(online),
           "--init-encoder", str(encoder), *(["--resume"] if (online / "checkpoint.pt").exists() else []))
    return 0


def cmd_pretrain_encoder(args: argparse.Namespace) -> int:
    pretrain_stage(args.bag, args.agent, args.updates, args.out, args)
    print(json.dumps({"encoder": args.out, "bag": args.bag, "agent": args.agent, "updates": args.updates}))
    return 0


def cmd_pretrain_list(args: argparse.Namespace) -> int:
    from sslrl_core.pretrain import available_pretrain_configs, load_pretrain_config

    for name in available_pretrain_configs():
        cfg = load_pretrain_config(name)
        print(f"{name:26s} {cfg.description} [{cfg.total_env_steps} env steps]")
    return 0


def add_parser(sub: argparse._SubParsersAction) -> None:
    pre = sub.add_parser("pretrain", help="pre-training framework: Pretrain-X, Pretrain-Random-X, Longer-X",
                         description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    verbs = pre.add_subparsers(dest="pretrain_command", required=True)
    p = verbs.add_parser("run", help="run one configuration of config/pretrain/ end to end")
    p.add_argument("config", help="name (see `sslrl pretrain list`) or YAML file")
    p.add_argument("--out", required=True, help="experiment directory (data, encoder.pt, online run)")
    p.add_argument("--bag", help="pre-train on this recording instead of collecting one")
    p.set_defaults(func=cmd_pretrain_run, passthrough=True,
                   interrupt_hint="rerun the same command: finished stages are skipped, a stopped training resumes")
    p = verbs.add_parser("encoder", help="train an encoder with an agent preset's SSL losses only, on a bag")
    p.add_argument("--bag", required=True, help="transition recording (sslrl train --record-bag)")
    p.add_argument("--agent", required=True, help="agent preset whose SSL losses train the encoder, e.g. curl")
    p.add_argument("--updates", type=int, required=True, help="SSL updates (the paper matches the online updates)")
    p.add_argument("--out", required=True, help="encoder file to write (load with sslrl train --init-encoder)")
    p.add_argument("--batch-size", type=int)
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override an agent field")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--device", default="auto")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_pretrain_encoder)
    p = verbs.add_parser("list", help="list the configurations of config/pretrain/")
    p.set_defaults(func=cmd_pretrain_list)
