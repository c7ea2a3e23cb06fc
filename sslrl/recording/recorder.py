"""``BagRecorder``: every transition of a run into a rosbag2 MCAP bag (a ``TransitionObserver``).

The recorder knows nothing of the workspace or of ROS: ``sslrl train --record-bag`` passes it to the
workspace as an observer and the ROS learner node calls the same three methods. Topics are listed in
:mod:`sslrl.recording.topics`.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sslrl.recording import topics as T
from sslrl.recording.storage import MAX_CHUNK_BYTES, BagWriter


def default_camera_names(count: int) -> tuple[str, ...]:
    """The robot and its twin stack two cameras, ``top`` then ``front``; anything else is numbered."""
    if count == 2:
        return ("top", "front")
    return ("camera",) if count == 1 else tuple(f"camera{i}" for i in range(count))


class BagRecorder:
    """Writes the newest frame of each observation per camera, the action, reward, episode boundaries and
    what ``info`` carries (pose, target, distance, success, the named extra arrays), all stamped.

    ``clock`` gives the step time in nanoseconds (wall clock by default; the ROS learner passes its node's
    clock); an ``info["stamp_ns"]`` overrides it for that step. Step times are made strictly increasing.
    """

    def __init__(self, path: str | Path, obs_shape: Sequence[int], frame_stack: int, action_dim: int, *,
                 camera_names: Sequence[str] | None = None, split_size_mb: float = 0.0,
                 compression: str = "zstd", chunk_size_kb: int = MAX_CHUNK_BYTES // 1024,
                 extra_topics: Mapping[str, str] | None = None, env: str = "",
                 info: Mapping[str, Any] | None = None, clock: Callable[[], int] = time.time_ns) -> None:
        channels = int(obs_shape[0])
        if frame_stack < 1 or channels % frame_stack or (channels // frame_stack) % 3:
            raise ValueError(f"cannot record observations of shape {tuple(obs_shape)} with {frame_stack} stacked "
                             "frames: each frame must be 3 (rgb) channels per camera")
        cameras = tuple(camera_names) if camera_names else default_camera_names(channels // frame_stack // 3)
        extras = dict(extra_topics or {})
        for key, topic in extras.items():
            if not topic.startswith("/") or topic in T.FIXED_TOPICS or topic.startswith("/sslrl/obs/"):
                raise ValueError(f"extra topic {topic!r} for info[{key!r}] must be an absolute name that is not "
                                 "one of the recording's own topics")
        if compression not in ("zstd", "none"):
            raise ValueError(f"compression must be zstd or none, got {compression!r}")
        self.meta = T.RecordingMeta(tuple(int(v) for v in obs_shape), int(frame_stack), int(action_dim), cameras,
                                    extras, env, dict(info or {}))
        self.frame_channels = channels // frame_stack
        self.clock = clock
        self.ts = T.typestore()
        self.writer = BagWriter(path, split_bytes=int(split_size_mb * 2**20), chunk_bytes=chunk_size_kb * 1024,
                                compress=compression == "zstd",
                                custom_data={"sslrl.format": T.FORMAT, "sslrl.meta": self.meta.to_json()},
                                on_new_file=self._write_meta)
        self.writer.add_topic(T.META, T.STRING_TYPE, T.LATCHED_QOS)
        for topic in self.meta.image_topics:
            self.writer.add_topic(topic, T.IMAGE_TYPE, T.STREAM_QOS)
        for topic in (T.ACTION, T.REWARD, T.EPISODE):
            self.writer.add_topic(topic, T.FIXED_TOPICS[topic], T.STREAM_QOS)
        for topic in extras.values():
            self.writer.add_topic(topic, T.ARRAY_TYPE, T.STREAM_QOS)
        self._types = self.ts.types
        self._last_stamp = 0
        self.steps = 0
        self.episodes = 0

    @property
    def path(self) -> Path:
        return self.writer.path

    # --- TransitionObserver --------------------------------------------------------------------------
    def on_reset(self, obs: np.ndarray, info: dict[str, Any]) -> None:
        t = self._stamp(info)
        self._write_frame(t, obs)
        self._write(T.EPISODE, t, self._types[T.STRING_TYPE](data=T.RESET))
        self._write_info(t, info)
        self.episodes += 1
        self.writer.end_step()

    def on_step(self, action: np.ndarray, reward: float, next_obs: np.ndarray, terminated: bool, truncated: bool,
                info: dict[str, Any]) -> None:
        t = self._stamp(info)
        action = np.asarray(action, dtype=np.float32).reshape(-1)
        if action.shape != (self.meta.action_dim,):
            raise ValueError(f"action must have {self.meta.action_dim} elements, got shape {action.shape}")
        self._write_frame(t, next_obs)
        self._write(T.ACTION, t, self._array("action", action))
        self._write(T.REWARD, t, self._types[T.FLOAT_TYPE](data=float(reward)))
        if terminated or truncated:  # a termination wins: it is what the buffer's not_done records
            self._write(T.EPISODE, t, self._types[T.STRING_TYPE](data=T.TERMINATED if terminated else T.TRUNCATED))
        self._write_info(t, info)
        self.steps += 1
        # Ending a chunk with the episode keeps a killed run's loss to the episode in progress.
        self.writer.end_step(flush=bool(terminated or truncated))

    def close(self) -> None:
        self.writer.close()

    def __enter__(self) -> BagRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- messages ------------------------------------------------------------------------------------
    def _stamp(self, info: Mapping[str, Any]) -> int:
        t = int(info.get("stamp_ns", 0)) or int(self.clock())
        self._last_stamp = max(t, self._last_stamp + 1)
        return self._last_stamp

    def _header(self, t: int, frame_id: str) -> Any:
        stamp = self._types["builtin_interfaces/msg/Time"](sec=t // 10**9, nanosec=t % 10**9)
        return self._types["std_msgs/msg/Header"](stamp=stamp, frame_id=frame_id)

    def _write(self, topic: str, t: int, msg: Any) -> None:
        self.writer.write(topic, t, self.ts.serialize_cdr(msg, msg.__msgtype__))

    def _write_meta(self, t: int) -> None:
        self._write(T.META, t, self._types[T.STRING_TYPE](data=self.meta.to_json()))

    def _write_frame(self, t: int, obs: np.ndarray) -> None:
        obs = np.asarray(obs)
        if obs.shape != self.meta.obs_shape or obs.dtype != np.uint8:
            raise ValueError(f"observation must be uint8 {self.meta.obs_shape}, got {obs.dtype} {obs.shape}")
        newest = obs[-self.frame_channels:]
        height, width = newest.shape[1:]
        for i, camera in enumerate(self.meta.cameras):
            rgb = np.ascontiguousarray(newest[3 * i:3 * i + 3].transpose(1, 2, 0))
            msg = self._types[T.IMAGE_TYPE](header=self._header(t, camera), height=height, width=width,
                                            encoding="rgb8", is_bigendian=0, step=3 * width, data=rgb.reshape(-1))
            self._write(T.image_topic(camera), t, msg)

    def _array(self, label: str, values: np.ndarray) -> Any:
        values = np.asarray(values, dtype=np.float32).reshape(-1)
        dim = self._types["std_msgs/msg/MultiArrayDimension"](label=label, size=values.size, stride=values.size)
        layout = self._types["std_msgs/msg/MultiArrayLayout"](dim=[dim], data_offset=0)
        return self._types[T.ARRAY_TYPE](layout=layout, data=values)

    def _write_info(self, t: int, info: Mapping[str, Any]) -> None:
        written: set[str] = set()
        for key, (topic, scale) in T.INFO_POINTS.items():
            if key in info and topic not in written:
                x, y, z = (float(v) * scale for v in np.asarray(info[key], dtype=np.float64).reshape(3))
                point = self._types["geometry_msgs/msg/Point"](x=x, y=y, z=z)
                self._write_lazy(topic, t, self._types[T.POINT_TYPE](header=self._header(t, T.BASE_FRAME),
                                                                      point=point))
                written.add(topic)
        for key, (topic, scale) in T.INFO_SCALARS.items():
            if key in info and topic not in written:
                self._write_lazy(topic, t, self._types[T.FLOAT_TYPE](data=float(info[key]) * scale))
                written.add(topic)
        for key, topic in T.INFO_FLAGS.items():
            if key in info:
                self._write_lazy(topic, t, self._types[T.BOOL_TYPE](data=bool(info[key])))
        for key, topic in self.meta.extra_topics.items():
            if key in info:
                self._write(topic, t, self._array(key, info[key]))

    def _write_lazy(self, topic: str, t: int, msg: Any) -> None:
        # Pose, target, distance and success exist only where the env reports them: declare on first use.
        self.writer.add_topic(topic, T.FIXED_TOPICS[topic], T.STREAM_QOS)
        self._write(topic, t, msg)
