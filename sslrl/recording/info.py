"""``sslrl bag info``: what a recording holds (topics, counts, duration, episodes, returns) without images."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sslrl.recording.reader import EpisodeInfo, episode_structure, iter_steps, open_bag


@dataclass
class BagSummary:
    path: str
    files: list[str]
    recovered: bool
    """Read without metadata.yaml: a killed recording, up to its last complete chunk."""
    truncated: bool
    env: str
    obs_shape: tuple[int, ...]
    frame_stack: int
    action_dim: int
    cameras: tuple[str, ...]
    topics: list[tuple[str, str, int]]
    """(topic, type, message count), in the order they first appear."""
    start_ns: int
    duration_s: float
    transitions: int
    episodes: list[EpisodeInfo]

    @property
    def returns(self) -> list[float]:
        """Returns of the episodes that ended (terminated or truncated)."""
        return [e.episode_return for e in self.episodes if e.end != "open"]

    def to_dict(self) -> dict[str, Any]:
        returns = self.returns
        return {
            "path": self.path, "files": self.files, "recovered": self.recovered, "truncated": self.truncated,
            "env": self.env, "obs_shape": list(self.obs_shape), "frame_stack": self.frame_stack,
            "action_dim": self.action_dim, "cameras": list(self.cameras),
            "topics": [{"name": n, "type": t, "count": c} for n, t, c in self.topics],
            "start_ns": self.start_ns, "duration_s": self.duration_s, "transitions": self.transitions,
            "episodes": len(self.episodes), "complete_episodes": len(returns), "returns": returns,
            "mean_return": float(np.mean(returns)) if returns else None,
        }


def summarize(path: str | Path) -> BagSummary:
    source = open_bag(path)
    episodes, transitions, _ = episode_structure(iter_steps(source, decode_images=False))
    meta = source.meta
    first, last = source.first_stamp or 0, source.last_stamp or 0
    return BagSummary(
        path=str(source.path), files=[f.name for f in source.files], recovered=source.recovered,
        truncated=source.truncated, env=meta.env, obs_shape=meta.obs_shape, frame_stack=meta.frame_stack,
        action_dim=meta.action_dim, cameras=meta.cameras,
        topics=[(t, source.topic_types[t], n) for t, n in source.topic_counts.items()],
        start_ns=first, duration_s=(last - first) / 1e9, transitions=transitions, episodes=episodes)


def format_summary(summary: BagSummary) -> str:
    s = summary
    state = ("killed recording (no metadata.yaml): read up to its last complete step; `sslrl bag recover "
             f"{s.path} NEW_BAG` writes these steps into a closed bag" if s.recovered else "closed")
    width = max((len(t) for t, _, _ in s.topics), default=10)
    lines = [
        f"Bag:          {s.path} ({state})",
        f"Files:        {', '.join(s.files)}",
        f"Env:          {s.env or 'unknown'}; observation {list(s.obs_shape)} ({s.frame_stack} stacked), "
        f"cameras {', '.join(s.cameras)}; action dim {s.action_dim}",
        f"Duration:     {s.duration_s:.3f} s",
        f"Transitions:  {s.transitions}",
        "Topics:",
        *(f"  {name:<{width}}  {count:>8}  {msgtype}" for name, msgtype, count in s.topics),
    ]
    returns = s.returns
    open_count = len(s.episodes) - len(returns)
    lines.append(f"Episodes:     {len(s.episodes)} ({len(returns)} complete"
                 + (f", {open_count} open)" if open_count else ")"))
    if returns:
        lines.append(f"Returns:      mean {np.mean(returns):.2f}, min {np.min(returns):.2f}, max {np.max(returns):.2f}")
    for e in s.episodes:
        lines.append(f"  episode {e.index:>4}: {e.length:>5} steps, return {e.episode_return:10.3f}, {e.end}")
    return "\n".join(lines)
