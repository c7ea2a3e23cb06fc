"""The GPU benchmark: one prepared run that prints one JSON object (partial results too, if something fails).

Measures, on the device the learner would use:

- the full update (``SACAgent.train_step``: sample from the replay + augment + SAC + SSL) of SAC-Aug(100),
  DrQ, CURL and ELo-SACv3 at batch 128 and 512: ``latency`` is each update bracketed by
  ``torch.cuda.synchronize()`` (median and p90), ``pipelined_ms`` is N updates back to back with one
  synchronisation at the end (what a training loop sees when nothing waits for the device);
- host-to-device bytes per update (what the replay's staging buffers uploaded) and peak device memory;
- cheetah-run env steps/s (action repeat 4, one 100x100 render per step) with the GL renderer it got
  (``MUJOCO_GL=egl`` on the CUDA device is chosen automatically by ``sim_twin.gl``);
- an acting step (batch 1 forward + copy back) and the projected wall time of a 100k-env-step cheetah-run
  run: 25k agent steps, each one env step, one act and one update, summed without overlap (an upper bound);
- twin reacher env steps/s (two 100x100 renders per step) and the projected GPU-hours of the paper's robot
  figure (``sslrl bench --suite paper-robot``: five agents x 10 seeds x 100k agent steps at action repeat 1, each
  one twin step, one act and one batch-512 update; SAC-NoAug priced as SAC-Aug(100) and ELo-SAC as ELo-SACv3,
  whose updates cost the same per batch up to their loss mix; frames of 9 channels here, 6 on the robot);
- ``checks``: the device ring, the pinned gathers and the prefetcher give the host buffer's batches bit for bit.

The replay holds synthetic frames (the update's cost does not depend on the pixels). ``--device cpu`` runs
tiny settings (batch 8 and 16, two updates) so CI and a CPU host can check the script works; its numbers
say nothing about a GPU. A total time guard (``--budget``, 330 s) skips what no longer fits and ends a
measurement that overruns, so a one-shot run on an unseen GPU host always prints its JSON.

Usage: python benchmarks/bench_gpu.py [--device auto|cuda|cpu] [--quick] [--compile MODE] [--out FILE]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import platform
import signal
import statistics
import sys
import time
import traceback
from typing import Any

import numpy as np
import torch

from sim_twin.gl import configure_gl

configure_gl()  # before dm_control/mujoco load: EGL, on this process's GPU where there is one

from sslrl_core.accelerator import COMPILE_MODES  # noqa: E402
from sslrl_core.config import load_agent_config  # noqa: E402
from sslrl_core.sac import SACAgent  # noqa: E402

OBS = (9, 100, 100)
ACTION_DIM = 6
AGENTS = ("sac-aug-100", "drq", "curl", "elo-sac-v3")
RUN_ENV_STEPS = 100_000
CHEETAH_ACTION_REPEAT = 4


class BudgetExceeded(Exception):
    pass


class Guard:
    """The total time budget: ``left()`` for planning, and an alarm that interrupts an overrunning step."""

    def __init__(self, budget_s: float) -> None:
        self.deadline = time.monotonic() + budget_s

    def left(self) -> float:
        return self.deadline - time.monotonic()

    @contextlib.contextmanager
    def step(self, need_s: float):
        if self.left() < need_s:
            raise BudgetExceeded(f"skipped: {self.left():.0f} s of the time budget left, this needs ~{need_s:.0f} s")

        def on_alarm(signum, frame):
            raise BudgetExceeded("stopped: the total time budget ran out during this measurement")

        old = signal.signal(signal.SIGALRM, on_alarm)
        signal.alarm(max(1, int(self.left())))
        try:
            yield
        finally:
            signal.alarm(0)
            signal.signal(signal.SIGALRM, old)


def sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def percentile(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values), q))


def fill_replay(agent: SACAgent, transitions: int, seed: int = 0):
    """A replay of ``transitions`` synthetic transitions in 250-step episodes (frames cycled from a pool)."""
    rng = np.random.default_rng(seed)
    replay = agent.make_replay(transitions)
    pool = rng.integers(0, 256, (min(transitions + 1, 256), 3, 100, 100), dtype=np.uint8)
    obs = np.concatenate([pool[0]] * 3)
    replay.add_reset(obs)
    for t in range(transitions):
        obs = np.concatenate([obs[3:], pool[(t + 1) % len(pool)]])
        last = (t + 1) % 250 == 0
        replay.add(rng.uniform(-1, 1, ACTION_DIM).astype(np.float32), float(rng.normal()), obs, False, last)
        if last and t + 1 < transitions:
            replay.add_reset(obs)
    return replay


def uploaded_bytes(replay) -> int | None:
    staging = getattr(replay, "staging", None)
    return staging.bytes_uploaded if staging is not None else None


def batch_bytes(batch: int, replay) -> int:
    """Bytes of one sampled batch (two uint8 stacks + action, reward, not_done): what a host replay copies."""
    return batch * (2 * int(np.prod(OBS)) + 4 * (ACTION_DIM + 2))


def bench_update(name: str, batch: int, device: torch.device, warmup: int, updates: int, fill: int,
                 compile_mode: str | None = None) -> dict[str, Any]:
    cfg = load_agent_config(name, {"batch_size": batch})
    torch.manual_seed(0)
    agent = SACAgent(cfg, OBS, ACTION_DIM, device, seed=0, compile_mode=compile_mode)
    replay = fill_replay(agent, fill)
    rng = np.random.default_rng(0)
    if device.type == "cuda":
        torch.cuda.empty_cache()
        torch.cuda.reset_peak_memory_stats(device)
    t0 = time.perf_counter()
    for _ in range(warmup):
        agent.train_step(replay, rng)
    sync(device)
    warmup_s = time.perf_counter() - t0
    before = uploaded_bytes(replay)
    latency = []
    for _ in range(updates):
        sync(device)
        t0 = time.perf_counter()
        agent.train_step(replay, rng)
        sync(device)
        latency.append(time.perf_counter() - t0)
    sync(device)
    t0 = time.perf_counter()
    for _ in range(updates):
        metrics = agent.train_step(replay, rng)
    sync(device)
    pipelined = (time.perf_counter() - t0) / updates
    after = uploaded_bytes(replay)
    out = {
        "median_ms": round(1000 * statistics.median(latency), 3), "p90_ms": round(1000 * percentile(latency, 90), 3),
        "min_ms": round(1000 * min(latency), 3), "pipelined_ms": round(1000 * pipelined, 3),
        "updates_timed": updates, "warmup_updates": warmup, "warmup_s": round(warmup_s, 2),
        "replay": type(replay).__name__, "prefetch": agent._use_prefetch(replay),
        # What the replay's staging uploaded (None: a host replay on CPU); the augmentation's crop offsets,
        # 16 bytes per sample and view, come on top.
        "h2d_bytes_per_update": (None if before is None else round((after - before) / (2 * updates))),
        "batch_bytes": batch_bytes(batch, replay),
        "finite": bool(all(np.isfinite(float(v)) for v in metrics.values())),
    }
    if device.type == "cuda":
        out["peak_gpu_mem_mb"] = round(torch.cuda.max_memory_allocated(device) / 2**20, 1)
    out["act_ms"] = bench_act(agent, device)
    agent.close()
    return out


def bench_act(agent: SACAgent, device: torch.device, reps: int = 20) -> float:
    obs = np.random.default_rng(1).integers(0, 256, OBS, dtype=np.uint8)
    agent.act(obs)
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        agent.act(obs)  # returns a numpy action: includes the copy back, so it is synchronised
        times.append(time.perf_counter() - t0)
    return round(1000 * statistics.median(times), 3)


def check_data_path(device: torch.device, transitions: int = 600, batch: int = 64, steps: int = 6) -> dict[str, Any]:
    """The device path must give the host path's batches bit for bit: the device ring, pinned gathers, and
    the prefetcher (side stream, events, the write barrier) while the replay keeps growing."""
    from sslrl_core.device_replay import DeviceFrameReplay, PinnedFrameReplay, copy_contents
    from sslrl_core.prefetch import PrefetchSampler
    from sslrl_core.replay import FrameReplayBuffer

    def host_copy(src):
        dst = FrameReplayBuffer(src.capacity, src.obs_shape, src.frame_stack, src.action_shape, src.frame_capacity)
        copy_contents(src, dst)
        return dst

    def same(a, b) -> bool:
        return all(np.array_equal(np.asarray(x), y.cpu().numpy() if isinstance(y, torch.Tensor) else y)
                   for x, y in zip(a, b, strict=True))

    probe = SACAgent(load_agent_config("sac-aug-100"), OBS, ACTION_DIM, "cpu")
    source = fill_replay(probe, transitions)
    out: dict[str, Any] = {}
    idx = np.random.default_rng(2).integers(0, transitions, batch)
    for cls in (DeviceFrameReplay, PinnedFrameReplay):
        buf = cls(source.capacity, source.obs_shape, source.frame_stack, source.action_shape, source.frame_capacity,
                  device=device)
        copy_contents(source, buf)
        out[f"{cls.__name__}_equals_host"] = same(source.gather(idx), buf.gather(idx))
    # The prefetcher over a pinned replay that grows between batches, against the host buffer drawn in step.
    buf = PinnedFrameReplay(source.capacity, source.obs_shape, source.frame_stack, source.action_shape,
                            source.frame_capacity, device=device)
    copy_contents(source, buf)
    ref = host_copy(source)
    rng, ref_rng, data = np.random.default_rng(3), np.random.default_rng(3), np.random.default_rng(4)
    sampler = PrefetchSampler(buf, batch, rng, device)
    ok = True
    try:
        expected = ref.sample(batch, ref_rng)
        for _ in range(steps):
            got = sampler.next()
            ok &= same(expected, got)
            expected = ref.gather(ref.sample_indices(batch, ref_rng))  # drawn before the add, as the prefetcher
            frame = data.integers(0, 256, OBS, dtype=np.uint8)
            action = data.uniform(-1, 1, ACTION_DIM).astype(np.float32)
            for replay in (buf, ref):
                replay.add(action, 0.5, frame, False, False)
        sync(device)
    finally:
        sampler.close()
    out["prefetch_equals_host"] = bool(ok)
    out["ok"] = all(v for v in out.values())
    return out


def gl_renderer(env) -> str | None:
    try:
        from OpenGL import GL

        physics = env.unwrapped._env.physics
        with physics.contexts.gl.make_current() as ctx:
            return ctx.call(lambda: GL.glGetString(GL.GL_RENDERER).decode())
    except Exception as exc:  # only a label: never fail the benchmark for it
        return f"unknown ({type(exc).__name__})"


def bench_env(steps: int) -> dict[str, Any]:
    from sim_twin.dmc import make_env

    env = make_env("cheetah-run", seed=0)
    try:
        env.reset(seed=0)
        for _ in range(5):
            env.step(np.zeros(ACTION_DIM, np.float32))
        t0 = time.perf_counter()
        for _ in range(steps):
            env.step(np.full(ACTION_DIM, 0.1, np.float32))
        elapsed = time.perf_counter() - t0
        return {"steps_per_s": round(steps / elapsed, 2), "step_ms": round(1000 * elapsed / steps, 3),
                "steps": steps, "action_repeat": int(env.get_wrapper_attr("action_repeat")),
                "gl_renderer": gl_renderer(env), "MUJOCO_GL": os.environ.get("MUJOCO_GL"),
                "MUJOCO_EGL_DEVICE_ID": os.environ.get("MUJOCO_EGL_DEVICE_ID")}
    finally:
        env.close()


def projection(result: dict[str, Any]) -> dict[str, Any]:
    """Wall time of a 100k-env-step cheetah-run run per agent at batch 512 (or the largest batch measured)."""
    env = result.get("env", {})
    if "step_ms" not in env:
        return {"error": "no env measurement"}
    agent_steps = RUN_ENV_STEPS // env.get("action_repeat", CHEETAH_ACTION_REPEAT)
    out: dict[str, Any] = {"env_steps": RUN_ENV_STEPS, "agent_steps": agent_steps,
                           "note": "serial sum of env step + act + pipelined update per agent step (upper bound)"}
    for name, by_batch in result.get("update", {}).items():
        done = {int(b): r for b, r in by_batch.items() if isinstance(r, dict) and "pipelined_ms" in r}
        if not done:
            continue
        batch = 512 if 512 in done else max(done)
        r = done[batch]
        seconds = agent_steps * (env["step_ms"] + r["act_ms"] + r["pipelined_ms"]) / 1000
        out[name] = {"batch": batch, "minutes": round(seconds / 60, 2)}
    return out


def bench_twin_env(steps: int) -> dict[str, Any]:
    from sim_twin.reacher_env import make_env

    env = make_env("reacher", seed=0)
    try:
        env.reset(seed=0)
        t0 = time.perf_counter()
        for i in range(steps):
            env.step(np.array([0.3, -0.3, 0.3 if i % 20 < 10 else -0.3], np.float32))
        elapsed = time.perf_counter() - t0
        return {"steps_per_s": round(steps / elapsed, 2), "step_ms": round(1000 * elapsed / steps, 3), "steps": steps,
                "gl_renderer": gl_renderer(env)}
    finally:
        env.close()


ROBOT_FIGURE = {"sac-noaug": "sac-aug-100", "sac-aug-100": "sac-aug-100", "drq": "drq", "curl": "curl",
                "elo-sac": "elo-sac-v3"}
"""The paper-robot suite's agents and the measured agent each is priced as."""


def robot_projection(result: dict[str, Any], seeds: int = 10, agent_steps: int = RUN_ENV_STEPS) -> dict[str, Any]:
    """GPU-hours of the paper's robot figure (config/suites/paper-robot.yaml): per agent and seed, ``agent_steps``
    twin steps (action repeat 1) + acts + pipelined batch-512 updates, summed without overlap (an upper bound)."""
    env = result.get("twin_env", {})
    if "step_ms" not in env:
        return {"error": "no twin env measurement"}
    out: dict[str, Any] = {"agent_steps": agent_steps, "seeds": seeds, "twin_step_ms": env["step_ms"],
                           "note": "serial sum of twin step + act + pipelined update per agent step (upper bound)"}
    total = 0.0
    for agent, measured in ROBOT_FIGURE.items():
        done = {int(b): r for b, r in result.get("update", {}).get(measured, {}).items()
                if isinstance(r, dict) and "pipelined_ms" in r}
        if not done:
            out[agent] = {"error": f"{measured} was not measured"}
            continue
        batch = 512 if 512 in done else max(done)
        r = done[batch]
        hours = agent_steps * (env["step_ms"] + r["act_ms"] + r["pipelined_ms"]) / 1000 / 3600
        out[agent] = {"priced_as": measured, "batch": batch, "hours_per_seed": round(hours, 3),
                      "gpu_hours": round(hours * seeds, 2)}
        total += hours * seeds
    out["gpu_hours_total"] = round(total, 1)
    return out


def device_info(device: torch.device) -> dict[str, Any]:
    info: dict[str, Any] = {"device": str(device), "torch": torch.__version__, "python": platform.python_version(),
                            "host": platform.node(), "cpu_threads": torch.get_num_threads()}
    if device.type == "cuda":
        props = torch.cuda.get_device_properties(device)
        info.update({"gpu": props.name, "gpu_mem_gb": round(props.total_memory / 2**30, 1),
                     "capability": f"{props.major}.{props.minor}", "cuda": torch.version.cuda,
                     "cudnn": torch.backends.cudnn.version(), "tf32": torch.backends.cuda.matmul.allow_tf32,
                     "CUDA_VISIBLE_DEVICES": os.environ.get("CUDA_VISIBLE_DEVICES")})
    return info


def resolve(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    device = torch.device(name)
    if device.type == "cuda" and not torch.cuda.is_available():
        print(f"bench_gpu: --device {name}: this torch ({torch.__version__}) sees no CUDA device; install a CUDA "
              "build of torch (make venv TORCH_SPEC=torch) or use --device cpu", file=sys.stderr)
        raise SystemExit(2)
    return device


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default="auto", help="auto (CUDA if present), cuda, cuda:N or cpu")
    parser.add_argument("--agents", nargs="+", default=list(AGENTS))
    parser.add_argument("--batches", type=int, nargs="+", help="default 128 512 (CPU: 8 16)")
    parser.add_argument("--updates", type=int, help="timed updates per measurement (default 50, quick 15, CPU 2)")
    parser.add_argument("--warmup", type=int, help="untimed updates first (default 10, quick 3, CPU 1)")
    parser.add_argument("--env-steps", type=int, help="cheetah-run steps timed (default 400, quick 100, CPU 5)")
    parser.add_argument("--fill", type=int, help="transitions in the replay (default 5000, CPU 300)")
    parser.add_argument("--compile", choices=COMPILE_MODES, help="also time each agent at its largest batch "
                                                                  "with torch.compile in this mode")
    parser.add_argument("--quick", action="store_true", help="batch 512 only and fewer updates (~1 minute)")
    parser.add_argument("--budget", type=float, default=330.0, help="total time guard in seconds (default 330)")
    parser.add_argument("--out", help="also write the JSON to this file")
    args = parser.parse_args(argv)
    unknown = [a for a in args.agents if not (_preset_exists(a))]
    if unknown:
        parser.error(f"--agents: unknown preset(s) {', '.join(unknown)}")
    if any(b < 2 for b in args.batches or []):
        parser.error("--batches: every batch must be >= 2")
    return args


def _preset_exists(name: str) -> bool:
    try:
        load_agent_config(name)
    except Exception:
        return False
    return True


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    device = resolve(args.device)
    cpu = device.type == "cpu"
    defaults = ({"batches": [8, 16], "updates": 2, "warmup": 1, "env_steps": 5, "fill": 300} if cpu else
                {"batches": [512] if args.quick else [128, 512], "updates": 15 if args.quick else 50,
                 "warmup": 3 if args.quick else 10, "env_steps": 100 if args.quick else 400, "fill": 5000})
    for key, value in defaults.items():
        if getattr(args, key) is None:
            setattr(args, key, value)
    guard = Guard(args.budget)
    started = time.monotonic()
    result: dict[str, Any] = {"info": device_info(device), "settings": {
        k: getattr(args, k) for k in ("agents", "batches", "updates", "warmup", "env_steps", "fill", "compile",
                                      "quick", "budget")}, "update": {}, "errors": []}
    if cpu:
        result["note"] = "CPU run with tiny settings: it checks the script, its numbers say nothing about a GPU"

    def record_error(where: str, exc: BaseException) -> dict[str, str]:
        line = f"{type(exc).__name__}: {exc}"
        if not isinstance(exc, BudgetExceeded):
            result["errors"].append({"where": where, "error": line, "traceback": traceback.format_exc(limit=4)})
        return {"error": line}

    try:
        try:
            with guard.step(10):
                result["env"] = bench_env(args.env_steps)
        except Exception as exc:
            result["env"] = record_error("env", exc)
        try:
            with guard.step(10):
                result["twin_env"] = bench_twin_env(max(5, args.env_steps // 4))
        except Exception as exc:
            result["twin_env"] = record_error("twin_env", exc)
        try:
            with guard.step(15):
                result["checks"] = check_data_path(device)
            if not result["checks"]["ok"]:
                result["errors"].append({"where": "checks", "error": "the device data path differs from the host's"})
        except Exception as exc:
            result["checks"] = record_error("checks", exc)
        per_update_guess = 0.05 if not cpu else 1.0
        for batch in args.batches:
            for name in args.agents:
                where = f"update {name} batch {batch}"
                need = (args.warmup + 2 * args.updates) * per_update_guess * batch / 512 + 5
                try:
                    with guard.step(need):
                        entry = bench_update(name, batch, device, args.warmup, args.updates, args.fill)
                except Exception as exc:
                    entry = record_error(where, exc)
                    if device.type == "cuda":
                        torch.cuda.empty_cache()
                result["update"].setdefault(name, {})[str(batch)] = entry
                print(f"bench_gpu: {where}: {json.dumps(entry)}", file=sys.stderr, flush=True)
        if args.compile:
            batch = max(args.batches)
            for name in args.agents:
                where = f"compiled {name} batch {batch}"
                try:
                    with guard.step(90):
                        entry = bench_update(name, batch, device, args.warmup + 3, args.updates, args.fill,
                                             compile_mode=args.compile)
                except Exception as exc:
                    entry = record_error(where, exc)
                result.setdefault("compiled", {"mode": args.compile})[name] = {str(batch): entry}
                print(f"bench_gpu: {where}: {json.dumps(entry)}", file=sys.stderr, flush=True)
    except KeyboardInterrupt:
        result["errors"].append({"where": "run", "error": "interrupted (Ctrl-C): partial results"})
    finally:
        result["projected_100k_run"] = projection(result)
        result["projected_paper_robot"] = robot_projection(result)
        result["wall_s"] = round(time.monotonic() - started, 1)
        text = json.dumps(result, indent=2)
        print(text, flush=True)
        if args.out:
            with open(args.out, "w") as fh:
                fh.write(text + "\n")
    return 1 if result["errors"] else 0


if __name__ == "__main__":
    sys.exit(main())
