"""``sslrl video``: evaluation episodes of a trained agent, or the episodes of a recording, as MP4.

Every frame shows the newest view of each camera side by side (upscaled, nearest neighbour) under a banner with
the episode, step, reward and return. One frame per episode start and one per step: an episode of N steps gives
N + 1 frames. Encoding is imageio's ffmpeg writer (libx264).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from pathlib import Path

import numpy as np

from calibration.overlays import BANNER_HEIGHT_PX, draw_banner

DEFAULT_FPS = 10


def compose_frame(obs: np.ndarray, frame_stack: int, scale: int, lines: list[str]) -> np.ndarray:
    """(C, H, W) observation -> HxWx3 frame: the newest frame's camera views side by side, a banner on top."""
    obs = np.asarray(obs)
    per_frame = obs.shape[0] // max(1, frame_stack)
    newest = obs[-per_frame:]
    if per_frame % 3:
        raise ValueError(f"observations of {obs.shape[0]} channels at frame stack {frame_stack} are not RGB views")
    views = [newest[i:i + 3].transpose(1, 2, 0) for i in range(0, per_frame, 3)]
    row = np.concatenate(views, axis=1)
    row = np.repeat(np.repeat(row, scale, axis=0), scale, axis=1)
    banner = np.zeros((BANNER_HEIGHT_PX * len(lines), row.shape[1], 3), np.uint8)
    frame = np.concatenate([draw_banner(banner, lines), row], axis=0)
    pad_h, pad_w = frame.shape[0] % 2, frame.shape[1] % 2  # yuv420p needs even sides
    if pad_h or pad_w:
        frame = np.pad(frame, ((0, pad_h), (0, pad_w), (0, 0)))
    return np.ascontiguousarray(frame)


def _lines(episode: int, step: int, reward: float | None, total: float) -> list[str]:
    score = "reset" if reward is None else f"reward {reward:+.3f}"
    return [f"episode {episode}  step {step}  {score}  return {total:+.3f}"]


def write_video(frames: Iterable[np.ndarray], path: str | Path, fps: int = DEFAULT_FPS) -> int:
    """Encode HxWx3 uint8 frames to an MP4; returns the number of frames written."""
    import imageio.v2 as imageio

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    count = 0
    with imageio.get_writer(path, fps=fps, codec="libx264", macro_block_size=2, quality=8) as writer:
        for frame in frames:
            writer.append_data(frame)
            count += 1
    if count == 0:
        path.unlink(missing_ok=True)
        raise ValueError("no frames to write: the source has no episodes")
    return count


# ----------------------------------------------------------------------------------------------- from an agent
def agent_frames(checkpoint: str | Path, env_name: str | None, episodes: int, scale: int = 3, seed: int = 0,
                 env_kwargs: dict | None = None, device: str = "cpu") -> Iterator[np.ndarray]:
    """Deterministic evaluation episodes of the run's agent on ``env_name`` (default: the run's own env). The run
    is read now, so that a directory that is not a usable run fails before a video file is opened."""
    from dataclasses import replace

    from sslrl_core.run import load_run

    run = load_run(checkpoint)
    kwargs = {**run.train.env_kwargs, **(env_kwargs or {})}
    train_cfg = replace(run.train, env=env_name or run.train.env, env_kwargs=kwargs, device=device)
    return _episodes(run, train_cfg, episodes, scale, seed, device)


def _episodes(run, train_cfg, episodes: int, scale: int, seed: int, device: str) -> Iterator[np.ndarray]:
    import torch

    from sslrl.envs import env_factory

    env = env_factory(train_cfg)(seed)
    try:
        frame_stack = int(env.get_wrapper_attr("frame_stack"))
        agent = run.make_agent(torch.device(device), seed, env.observation_space, env.action_space, frame_stack)
        for episode in range(episodes):
            obs, _ = env.reset(seed=seed + episode)
            total, step, done = 0.0, 0, False
            yield compose_frame(obs, frame_stack, scale, _lines(episode, step, None, total))
            while not done:
                action = agent.act(obs, 0, eval_mode=True)
                obs, reward, terminated, truncated, _ = env.step(action)
                step += 1
                total += float(reward)
                done = terminated or truncated
                yield compose_frame(obs, frame_stack, scale, _lines(episode, step, float(reward), total))
    finally:
        env.close()


# ----------------------------------------------------------------------------------------------- from a bag
def bag_frames(bag: str | Path, scale: int = 3, episodes: int | None = None) -> Iterator[np.ndarray]:
    """The recorded episodes (the first ``episodes`` of them when given), frames as recorded."""
    from sslrl.recording.reader import iter_steps, open_bag

    source = open_bag(bag)
    episode, step, total = -1, 0, 0.0
    for item in iter_steps(source):
        if item.kind == "reset":
            episode += 1
            if episodes is not None and episode >= episodes:
                return
            step, total = 0, 0.0
            yield compose_frame(item.frame, 1, scale, _lines(episode, step, None, total))
            continue
        if episode < 0:
            continue  # a split file's first steps belong to an episode that started before it
        step += 1
        total += float(item.reward)
        yield compose_frame(item.frame, 1, scale, _lines(episode, step, float(item.reward), total))
