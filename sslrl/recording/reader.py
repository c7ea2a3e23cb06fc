"""Reading a transition recording back: steps in order, or the whole bag as a ``FrameReplayBuffer``.

A closed bag (with metadata.yaml) is read strictly: every listed file must be complete. A bag without
metadata.yaml is a recording whose process was killed: its MCAP files are read up to their last complete
chunk, and a step cut in half at the very end is dropped. Anything else that does not fit the format of
:mod:`sslrl.recording.topics` raises :class:`BagError` with what is wrong.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from sslrl.recording import topics as T
from sslrl.recording.scan import BagError, ChannelInfo, McapScanner
from sslrl_core.replay import FrameReplayBuffer

__all__ = ["BagError", "BagSource", "LoadedBag", "Step", "iter_steps", "load_bag", "open_bag"]


def _split_index(path: Path) -> tuple[int, str]:
    match = re.search(r"_(\d+)\.mcap$", path.name)
    return (int(match.group(1)) if match else -1, path.name)


@dataclass
class BagSource:
    """An opened bag: its files, its metadata.yaml (None for a killed recording) and its self-description."""

    path: Path
    files: list[Path]
    metadata: dict[str, Any] | None
    meta: T.RecordingMeta | None = None
    scanners: list[McapScanner] = field(default_factory=list)

    lenient: bool = False
    """Read a bag with metadata.yaml like a killed recording (``sslrl bag recover`` of a damaged closed bag)."""

    @property
    def recovered(self) -> bool:
        """True for a bag read without metadata.yaml (up to its last complete chunk)."""
        return self.metadata is None or self.lenient

    @property
    def strict(self) -> bool:
        return not self.recovered

    topic_counts: dict[str, int] = field(default_factory=dict)
    topic_types: dict[str, str] = field(default_factory=dict)
    first_stamp: int | None = None
    last_stamp: int | None = None

    def messages(self) -> Iterator[tuple[ChannelInfo, int, bytes]]:
        """Every message of every file in write order; counts topics and times on the way."""
        self.scanners, self.topic_counts, self.topic_types = [], {}, {}
        self.first_stamp = self.last_stamp = None
        for i, path in enumerate(self.files):
            scanner = McapScanner(path, strict=self.strict, last=i == len(self.files) - 1)
            self.scanners.append(scanner)
            for channel, t, data in scanner.messages():
                self.topic_counts[channel.topic] = self.topic_counts.get(channel.topic, 0) + 1
                self.topic_types[channel.topic] = channel.msgtype
                self.first_stamp = t if self.first_stamp is None else min(self.first_stamp, t)
                self.last_stamp = t if self.last_stamp is None else max(self.last_stamp, t)
                yield channel, t, data

    @property
    def truncated(self) -> bool:
        return any(s.state.truncated_at is not None for s in self.scanners)


def _read_metadata(path: Path) -> dict[str, Any]:
    try:
        data = yaml.safe_load(path.read_text())
        info = data["rosbag2_bagfile_information"]
        files = [str(f) for f in info["relative_file_paths"]]
        storage = info["storage_identifier"]
    except (OSError, yaml.YAMLError, KeyError, TypeError) as exc:
        raise BagError(f"{path}: not a rosbag2 metadata.yaml ({exc})") from exc
    if storage != "mcap":
        raise BagError(f"{path.parent}: storage {storage!r}; transition recordings are MCAP bags "
                       "(convert with `ros2 bag convert` to MCAP first)")
    info["relative_file_paths"] = files
    return info


def open_bag(path: str | Path, lenient: bool = False) -> BagSource:
    """Open a bag directory (or a single .mcap file) and read its self-description. ``lenient`` reads a closed
    bag like a killed one: every file up to its last complete chunk (to recover a damaged bag)."""
    path = Path(path)
    if not path.exists():
        raise BagError(f"{path} does not exist")
    if path.is_file():
        if path.name == "metadata.yaml":
            return open_bag(path.parent)
        source = BagSource(path, [path], None)
    elif (path / "metadata.yaml").is_file():
        info = _read_metadata(path / "metadata.yaml")
        files = [path / name for name in info["relative_file_paths"]]
        missing = [str(f) for f in files if not f.is_file()]
        if missing:
            raise BagError(f"{path}: metadata.yaml lists files that are missing: {missing}")
        source = BagSource(path, files, info, lenient=lenient)
        topics = {t["topic_metadata"]["name"] for t in info.get("topics_with_message_count") or []}
        if T.META not in topics:
            raise BagError(f"{path} is a rosbag2 bag but not an sslrl transition recording: it has no {T.META} "
                           f"topic (its topics: {sorted(topics) or 'none'})")
    else:
        files = sorted(path.glob("*.mcap"), key=_split_index)
        if not files:
            raise BagError(f"{path}: no metadata.yaml and no .mcap files; not a rosbag2 MCAP bag")
        source = BagSource(path, files, None)
    source.meta = _first_meta(source)
    return source


def _first_meta(source: BagSource) -> T.RecordingMeta:
    messages = source.messages()
    try:
        first = next(messages, None)
    finally:
        messages.close()
    if first is None:
        raise BagError(f"{source.path}: no complete chunk survived; the recording holds no readable data"
                       if source.recovered else f"{source.path}: the bag holds no messages")
    channel, _, data = first
    if channel.topic != T.META:
        raise BagError(f"{source.path} is not an sslrl transition recording: it does not start with {T.META} "
                       f"(found {channel.topic} of type {channel.msgtype})")
    try:
        return T.RecordingMeta.from_json(T.typestore().deserialize_cdr(data, T.STRING_TYPE).data)
    except (ValueError, TypeError, KeyError) as exc:
        raise BagError(f"{source.path}: bad {T.META} message: {exc}") from exc


@dataclass
class Step:
    """One environment step: an episode start (``kind == "reset"``) or a transition (``"step"``)."""

    kind: str
    stamp: int
    frame: np.ndarray | None
    """The newest frame, all cameras stacked on the channel axis (None when images are not decoded)."""
    action: np.ndarray | None = None
    reward: float | None = None
    end: str | None = None
    """terminated or truncated on an episode's last transition."""
    values: dict[str, np.ndarray] = field(default_factory=dict)
    """pose, target (metres), distance (metres), success (0/1) and the extra arrays, where recorded."""


_VALUE_TOPICS = {T.POSE: "pose", T.TARGET: "target", T.DISTANCE: "distance", T.SUCCESS: "success"}


class _StepParser:
    def __init__(self, meta: T.RecordingMeta, decode_images: bool) -> None:
        self.meta = meta
        self.decode = decode_images
        self.ts = T.typestore()
        self.cameras = {T.image_topic(c): i for i, c in enumerate(meta.cameras)}
        self.extras = {topic: key for key, topic in meta.extra_topics.items()}
        channels, self.height, self.width = meta.obs_shape
        self.frame_channels = channels // meta.frame_stack

    def parse(self, stamp: int, group: list[tuple[ChannelInfo, bytes]]) -> tuple[Step | None, list[str]]:
        """The step of one timestamp's messages, or None and what is missing."""
        frame = np.zeros((self.frame_channels, self.height, self.width), np.uint8) if self.decode else None
        seen: set[str] = set()
        step = Step("step", stamp, frame)
        for channel, data in group:
            topic = channel.topic
            seen.add(topic)
            if topic in self.cameras:
                if self.decode:
                    i = self.cameras[topic]
                    frame[3 * i:3 * i + 3] = self._image(topic, data)
            elif topic == T.ACTION:
                step.action = np.array(self._msg(data, T.ARRAY_TYPE).data, np.float32)
            elif topic == T.REWARD:
                step.reward = float(self._msg(data, T.FLOAT_TYPE).data)
            elif topic == T.EPISODE:
                event = self._msg(data, T.STRING_TYPE).data
                if event not in T.EPISODE_EVENTS:
                    raise BagError(f"unknown episode event {event!r} at t={stamp}")
                if event == T.RESET:
                    step.kind = T.RESET
                else:
                    step.end = event
            elif topic in (T.POSE, T.TARGET):
                p = self._msg(data, T.POINT_TYPE).point
                step.values[_VALUE_TOPICS[topic]] = np.array([p.x, p.y, p.z], np.float32)
            elif topic in (T.DISTANCE, T.SUCCESS):
                msgtype = T.FLOAT_TYPE if topic == T.DISTANCE else T.BOOL_TYPE
                step.values[_VALUE_TOPICS[topic]] = np.array([float(self._msg(data, msgtype).data)], np.float32)
            elif topic in self.extras:
                step.values[self.extras[topic]] = np.array(self._msg(data, T.ARRAY_TYPE).data, np.float32)
        needed = set(self.cameras) if step.kind == T.RESET else set(self.cameras) | {T.ACTION, T.REWARD}
        missing = sorted(needed - seen)
        if missing:
            return None, missing
        if step.action is not None and step.action.shape != (self.meta.action_dim,):
            raise BagError(f"action at t={stamp} has shape {step.action.shape}, expected ({self.meta.action_dim},)")
        return step, []

    def _msg(self, data: bytes, msgtype: str) -> Any:
        return self.ts.deserialize_cdr(data, msgtype)

    def _image(self, topic: str, data: bytes) -> np.ndarray:
        img = self._msg(data, T.IMAGE_TYPE)
        if img.encoding != "rgb8" or (img.height, img.width) != (self.height, self.width):
            raise BagError(f"{topic}: {img.encoding} {img.height}x{img.width} image, the recording declares rgb8 "
                           f"{self.height}x{self.width}")
        rows = np.asarray(img.data, np.uint8).reshape(img.height, img.step)[:, :3 * img.width]
        return rows.reshape(img.height, img.width, 3).transpose(2, 0, 1)


def iter_steps(source: BagSource, decode_images: bool = True) -> Iterator[Step]:
    """Every complete step in time order. Messages of one step share its timestamp."""
    parser = _StepParser(source.meta, decode_images)
    pending: tuple[int, list[str]] | None = None  # an incomplete step: fine only as the very last one
    stamp, group = None, []
    last = -1

    def flush() -> Iterator[Step]:
        nonlocal pending
        if pending is not None:
            raise BagError(f"{source.path}: the step at t={pending[0]} lacks {pending[1]}; the bag is corrupt")
        step, missing = parser.parse(stamp, group)
        if step is None:
            pending = (stamp, missing)
        else:
            yield step

    for channel, t, data in source.messages():
        if channel.topic == T.META:
            if T.RecordingMeta.from_json(T.typestore().deserialize_cdr(data, T.STRING_TYPE).data) != source.meta:
                raise BagError(f"{source.path}: its files describe different recordings ({T.META} differs)")
            continue
        if t != stamp:
            if stamp is not None:
                yield from flush()
            if t < last:
                raise BagError(f"{source.path}: timestamps go back in time at t={t}; not a single recording")
            stamp, group, last = t, [], t
        group.append((channel, data))
    if stamp is not None:
        yield from flush()
    if pending is not None and not source.recovered:
        raise BagError(f"{source.path}: the last step (t={pending[0]}) lacks {pending[1]}; the bag is corrupt")


@dataclass
class EpisodeInfo:
    index: int
    first_transition: int
    length: int = 0
    episode_return: float = 0.0
    end: str = "open"
    """terminated, truncated, or open (the recording stopped, or a reset came, before it ended)."""
    start_stamp: int = 0
    end_stamp: int = 0


@dataclass
class LoadedBag:
    """A recording as a replay buffer plus what the buffer does not hold (per-frame values, episodes)."""

    buffer: FrameReplayBuffer
    meta: T.RecordingMeta
    episodes: list[EpisodeInfo]
    transition_frames: np.ndarray
    """(N, 2): frame numbers of each transition's observation and next observation."""
    frame_stamps: np.ndarray
    frame_values: dict[str, np.ndarray]
    """key -> (frames, d) float32, NaN where a frame did not record it (e.g. ``state``, ``pose``)."""
    recovered: bool

    def values(self, key: str, which: str = "obs") -> np.ndarray:
        """Per-transition values of ``key`` at the observation (``obs``) or the next one (``next``)."""
        if key not in self.frame_values:
            raise KeyError(f"the recording has no {key!r} values; it has {sorted(self.frame_values)}")
        return self.frame_values[key][self.transition_frames[:, 0 if which == "obs" else 1]]


def episode_structure(steps: Iterator[Step]) -> tuple[list[EpisodeInfo], int, int]:
    """Episodes (with returns), transitions and frames of a step stream; checks that episodes are well formed."""
    episodes: list[EpisodeInfo] = []
    transitions = frames = 0
    open_episode: EpisodeInfo | None = None
    for step in steps:
        frames += 1
        if step.kind == T.RESET:
            open_episode = EpisodeInfo(len(episodes), transitions, start_stamp=step.stamp, end_stamp=step.stamp)
            episodes.append(open_episode)
            continue
        if open_episode is None:
            raise BagError(f"transition at t={step.stamp} outside an episode (no reset before it); corrupt bag")
        open_episode.length += 1
        open_episode.episode_return += step.reward
        open_episode.end_stamp = step.stamp
        transitions += 1
        if step.end:
            open_episode.end = step.end
            open_episode = None
    return episodes, transitions, frames


def load_bag(path: str | Path, capacity: int | None = None) -> LoadedBag:
    """The recording as a ``FrameReplayBuffer`` (gathered batches equal the recorded run's buffer).

    ``capacity`` defaults to every transition of the bag; a smaller one keeps the latest transitions.
    """
    source = open_bag(path)
    meta = source.meta
    episodes, transitions, frames = episode_structure(iter_steps(source, decode_images=False))  # sizes first
    if transitions == 0:
        raise BagError(f"{source.path}: the recording holds no complete transition")
    exact = capacity is None or capacity >= transitions
    buffer = FrameReplayBuffer(capacity or transitions, meta.obs_shape, meta.frame_stack, (meta.action_dim,),
                               frame_capacity=max(frames, meta.frame_stack + 1) if exact else None)
    scratch = np.zeros(meta.obs_shape, np.uint8)
    stamps, transition_frames = [], []
    values: dict[str, list[tuple[int, np.ndarray]]] = {}
    for frame_number, step in enumerate(iter_steps(source)):
        scratch[-step.frame.shape[0]:] = step.frame  # the buffer keeps only the newest frame of an observation
        stamps.append(step.stamp)
        for key, value in step.values.items():
            values.setdefault(key, []).append((frame_number, value))
        if step.kind == T.RESET:
            buffer.add_reset(scratch)
        else:
            buffer.add(step.action, step.reward, scratch, step.end == T.TERMINATED, step.end == T.TRUNCATED)
            transition_frames.append((frame_number - 1, frame_number))
    if len(stamps) != frames:
        raise BagError(f"{source.path} changed while it was read ({frames} then {len(stamps)} steps)")
    frame_values = {}
    for key, items in values.items():
        dim = max(v.size for _, v in items)
        array = np.full((frames, dim), np.nan, np.float32)
        for i, v in items:
            array[i, :v.size] = v
        frame_values[key] = array
    return LoadedBag(buffer, meta, episodes, np.asarray(transition_frames, np.int64).reshape(-1, 2),
                     np.asarray(stamps, np.int64), frame_values, source.recovered)
