"""The recording format: topic names, message types, QoS profiles and the self-description message.

A recording is a rosbag2 bag (MCAP storage, version 9) of standard common_interfaces messages only. Every
message of one environment step carries the same bag timestamp (the step's time, strictly increasing per
step); messages with a header carry it as their stamp too. A step is either an episode start (its first
observation) or a transition (action, reward and the next observation).

===============================  ================================  =============================================
topic                            type                              per step
===============================  ================================  =============================================
``/sslrl/meta``                  std_msgs/msg/String               once per file: JSON self-description (latched)
``/sslrl/obs/<camera>/image``    sensor_msgs/msg/Image             newest frame of the observation, rgb8
``/sslrl/action``                std_msgs/msg/Float32MultiArray    transitions: the action, in [-1, 1]
``/sslrl/reward``                std_msgs/msg/Float32              transitions: the reward
``/sslrl/episode``               std_msgs/msg/String               ``reset`` at an episode's first observation;
                                                                   ``terminated`` / ``truncated`` on its last step
``/sslrl/pose``                  geometry_msgs/msg/PointStamped    tool position, metres, frame ``uarm_base``
``/sslrl/target``                geometry_msgs/msg/PointStamped    target (cube) position, metres, ``uarm_base``
``/sslrl/distance``              std_msgs/msg/Float32              tool-target distance, metres
``/sslrl/success``               std_msgs/msg/Bool                 tool within the success threshold
extra topics (e.g. ``/sslrl/state``)  std_msgs/msg/Float32MultiArray  any numeric ``info`` entry named at recording
===============================  ================================  =============================================

Pose, target, distance and success are written when the step's ``info`` carries them (the ROS env's
``tool_position_m`` / ``target_position_m``, the twin's ``tip_mm`` / ``cube_mm`` / ``distance_mm`` /
``success``). Only the newest frame of each observation is stored: stacks are rebuilt on loading, exactly
as the replay buffer rebuilds them.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from typing import Any

from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.typesys import Stores, get_typestore

FORMAT = "sslrl-transitions"
FORMAT_VERSION = 1
BASE_FRAME = "uarm_base"

META = "/sslrl/meta"
ACTION = "/sslrl/action"
REWARD = "/sslrl/reward"
EPISODE = "/sslrl/episode"
POSE = "/sslrl/pose"
TARGET = "/sslrl/target"
DISTANCE = "/sslrl/distance"
SUCCESS = "/sslrl/success"

IMAGE_TYPE = "sensor_msgs/msg/Image"
ARRAY_TYPE = "std_msgs/msg/Float32MultiArray"
FLOAT_TYPE = "std_msgs/msg/Float32"
STRING_TYPE = "std_msgs/msg/String"
POINT_TYPE = "geometry_msgs/msg/PointStamped"
BOOL_TYPE = "std_msgs/msg/Bool"

RESET, TERMINATED, TRUNCATED = "reset", "terminated", "truncated"
EPISODE_EVENTS = (RESET, TERMINATED, TRUNCATED)

# Fixed topics with their types; camera images and extra arrays are added per recording.
FIXED_TOPICS: dict[str, str] = {
    META: STRING_TYPE, ACTION: ARRAY_TYPE, REWARD: FLOAT_TYPE, EPISODE: STRING_TYPE,
    POSE: POINT_TYPE, TARGET: POINT_TYPE, DISTANCE: FLOAT_TYPE, SUCCESS: BOOL_TYPE,
}
# The per-step quantities of ``info`` that have their own topic: key -> (topic, scale to SI units).
INFO_POINTS: dict[str, tuple[str, float]] = {
    "tool_position_m": (POSE, 1.0), "tip_mm": (POSE, 1e-3),
    "target_position_m": (TARGET, 1.0), "cube_mm": (TARGET, 1e-3),
}
INFO_SCALARS: dict[str, tuple[str, float]] = {"distance_m": (DISTANCE, 1.0), "distance_mm": (DISTANCE, 1e-3)}
INFO_FLAGS: dict[str, str] = {"success": SUCCESS}


def image_topic(camera: str) -> str:
    return f"/sslrl/obs/{camera}/image"


def _qos(reliability: QosReliability, durability: QosDurability, depth: int) -> Qos:
    # Zero durations mean "unspecified" (the rmw default, i.e. infinite): every rosbag2 version parses them.
    zero = QosTime(0, 0)
    return Qos(QosHistory.KEEP_LAST, depth, reliability, durability, zero, zero, QosLiveliness.AUTOMATIC, zero,
               False)


# What `ros2 bag play` offers: the drivers' reliable profile (sensor-data subscribers still match it), and
# transient-local for the self-description so a late subscriber gets it, as rosbag2 does for latched topics.
STREAM_QOS = _qos(QosReliability.RELIABLE, QosDurability.VOLATILE, 10)
LATCHED_QOS = _qos(QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL, 1)

_TYPESTORE = None


def typestore():
    """The Jazzy typestore (built once: it is a few hundred message definitions)."""
    global _TYPESTORE
    if _TYPESTORE is None:
        _TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
    return _TYPESTORE


@dataclass
class RecordingMeta:
    """What a reader needs to rebuild observations, written as ``/sslrl/meta`` at the start of every file."""

    obs_shape: tuple[int, int, int]
    frame_stack: int
    action_dim: int
    cameras: tuple[str, ...]
    extra_topics: dict[str, str] = field(default_factory=dict)
    """info key -> topic of the extra Float32MultiArray streams (e.g. ``state`` -> ``/sslrl/state``)."""
    env: str = ""
    info: dict[str, Any] = field(default_factory=dict)
    """Free-form provenance (agent, seed, command line)."""
    format: str = FORMAT
    version: int = FORMAT_VERSION

    def __post_init__(self) -> None:
        self.obs_shape = tuple(int(v) for v in self.obs_shape)
        self.cameras = tuple(self.cameras)
        channels = self.obs_shape[0]
        if self.frame_stack < 1 or channels % self.frame_stack:
            raise ValueError(f"observation with {channels} channels cannot hold {self.frame_stack} stacked frames")
        if channels // self.frame_stack != 3 * len(self.cameras):
            raise ValueError(f"a frame of {channels // self.frame_stack} channels is not 3 (rgb) x "
                             f"{len(self.cameras)} camera(s) {list(self.cameras)}")
        if len(set(self.cameras)) != len(self.cameras) or not all(c.isidentifier() for c in self.cameras):
            raise ValueError(f"camera names must be distinct identifiers, got {list(self.cameras)}")

    @property
    def image_topics(self) -> list[str]:
        return [image_topic(c) for c in self.cameras]

    def topics(self) -> dict[str, str]:
        """Every topic of the recording with its message type."""
        out = dict(FIXED_TOPICS)
        out.update({t: IMAGE_TYPE for t in self.image_topics})
        out.update({t: ARRAY_TYPE for t in self.extra_topics.values()})
        return out

    def to_json(self) -> str:
        return json.dumps(asdict(self), sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> RecordingMeta:
        data = json.loads(text)
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            raise ValueError(f"{META} does not describe an {FORMAT} recording")
        if data.get("version") != FORMAT_VERSION:
            raise ValueError(f"recording format version {data.get('version')}, this reader knows {FORMAT_VERSION}")
        known = set(cls.__dataclass_fields__)
        return cls(**{k: v for k, v in data.items() if k in known})
