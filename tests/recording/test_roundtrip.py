"""Bag -> buffer round trip, the rosbag2 layout Jazzy's `ros2 bag info/play` read, and stamps."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader

from sslrl.recording import topics as T
from sslrl.recording.reader import load_bag
from tests.recording.helpers import record, synthetic_events

QOS_KEYS = {"history", "depth", "reliability", "durability", "deadline", "lifespan", "liveliness",
            "liveliness_lease_duration", "avoid_ros_namespace_conventions"}


def _assert_same_batches(reference, loaded) -> None:
    assert len(loaded) == len(reference) == reference.transitions_written
    indices = np.arange(reference.transitions_written)
    for a, b in zip(reference.gather(indices), loaded.gather(indices), strict=True):
        assert a.dtype == b.dtype and np.array_equal(a, b)


@pytest.mark.parametrize("obs_shape, frame_stack, split_mb", [
    ((9, 16, 16), 3, 0.0),       # DMControl: one camera, three stacked frames
    ((6, 12, 12), 1, 0.0),       # the twin and the robot: two cameras, one frame
    ((9, 16, 16), 3, 0.01),      # split into several files
])
def test_bag_to_buffer_round_trip_equals_the_original(tmp_path, obs_shape, frame_stack, split_mb):
    lengths, ends = [7, 1, 9, 4], ["truncated", "terminated", "terminated", "open"]
    events = list(synthetic_events(0, obs_shape, frame_stack, 2, lengths, ends))
    reference = record(tmp_path / "bag", events, obs_shape, frame_stack, 2, split_size_mb=split_mb,
                       extra_topics={"state": "/sslrl/state"})
    files = sorted(p.name for p in (tmp_path / "bag").glob("*.mcap"))
    assert (len(files) > 1) == (split_mb > 0)

    loaded = load_bag(tmp_path / "bag")
    _assert_same_batches(reference, loaded.buffer)
    assert not loaded.recovered
    assert [(e.length, e.end) for e in loaded.episodes] == list(zip(lengths, ends, strict=True))
    rewards = [p[1] for k, p in events if k == "step"]
    assert np.allclose([e.episode_return for e in loaded.episodes],
                       [sum(rewards[s:s + n]) for s, n in zip(np.cumsum([0, *lengths[:-1]]), lengths, strict=True)],
                       atol=1e-5)
    # not_done is 0 exactly on the terminated last steps; truncation bootstraps
    not_done = loaded.buffer.gather(np.arange(sum(lengths))).not_done[:, 0]
    assert np.flatnonzero(not_done == 0).tolist() == [7, 16]
    # per-frame values line up with the observations they were reported with
    states = np.array([p[1]["state"] if k == "reset" else p[5]["state"] for k, p in events], np.float32)
    assert np.allclose(loaded.values("state", "obs"), states[loaded.transition_frames[:, 0]])
    assert np.allclose(loaded.values("state", "next"), states[loaded.transition_frames[:, 1]])
    pose = loaded.frame_values["pose"]
    assert np.isnan(pose[0]).all() and np.allclose(pose[1], events[1][1][5]["tip_mm"] / 1000, atol=1e-6)
    assert np.allclose(loaded.frame_values["target"][0], events[0][1][1]["cube_mm"] / 1000, atol=1e-6)
    assert np.allclose(loaded.frame_values["distance"][1:8], 0.0125)


def test_a_smaller_capacity_keeps_the_latest_transitions(tmp_path):
    events = list(synthetic_events(1, (3, 8, 8), 1, 1, [20, 20], ["truncated", "truncated"], with_info=False))
    reference = record(tmp_path / "bag", events, (3, 8, 8), 1, 1)
    loaded = load_bag(tmp_path / "bag", capacity=10)
    assert len(loaded.buffer) == 10
    latest = np.arange(30, 40)
    for a, b in zip(reference.gather(latest), loaded.buffer.gather(latest), strict=True):
        assert np.array_equal(a, b)


def test_metadata_is_what_jazzy_ros2_bag_reads(tmp_path):
    obs_shape = (6, 10, 10)
    events = synthetic_events(2, obs_shape, 1, 3, [5, 5], ["truncated", "truncated"])
    record(tmp_path / "bag", events, obs_shape, 1, 3, split_size_mb=0.002)
    info = yaml.safe_load((tmp_path / "bag" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    files = sorted((tmp_path / "bag").glob("*.mcap"), key=lambda p: int(p.stem.rsplit("_", 1)[1]))
    assert info["relative_file_paths"] == [f.name for f in files] and len(files) > 1
    assert [f["path"] for f in info["files"]] == info["relative_file_paths"]
    assert sum(f["message_count"] for f in info["files"]) == info["message_count"]
    assert info["message_count"] == sum(t["message_count"] for t in info["topics_with_message_count"])
    assert info["duration"]["nanoseconds"] > 0 and info["starting_time"]["nanoseconds_since_epoch"] > 0
    # chunk (storage) compression: rosbag2 rejects MESSAGE compression with MCAP and leaves these empty
    assert info["compression_format"] == "" and info["compression_mode"] == ""
    assert all(b"zstd" in f.read_bytes() for f in files)
    assert isinstance(info["ros_distro"], str) and all(isinstance(v, str) for v in info["custom_data"].values())
    ts = T.typestore()
    topics = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert set(topics) >= {T.META, T.ACTION, T.REWARD, T.EPISODE, T.POSE, T.TARGET, T.DISTANCE, T.SUCCESS,
                           "/sslrl/obs/top/image", "/sslrl/obs/front/image"}
    for name, topic in topics.items():
        meta = topic["topic_metadata"]
        assert meta["serialization_format"] == "cdr"
        assert meta["type_description_hash"] == ts.hash_rihs01(meta["type"])
        (qos,) = meta["offered_qos_profiles"]
        assert set(qos) == QOS_KEYS and qos["history"] == "keep_last" and qos["reliability"] == "reliable"
        assert qos["durability"] == ("transient_local" if name == T.META else "volatile")
    assert topics["/sslrl/obs/top/image"]["message_count"] == 12 and topics[T.ACTION]["message_count"] == 10

    # independent readers: rosbags' Reader (summary and chunk indexes) and AnyReader (typed decoding)
    with Reader(tmp_path / "bag") as reader:
        assert reader.message_count == info["message_count"]
        for connection in reader.connections:
            assert connection.ext.offered_qos_profiles  # QoS also in each MCAP channel's metadata
        counts = {}
        for connection, _, _ in reader.messages():
            counts[connection.topic] = counts.get(connection.topic, 0) + 1
        assert counts == {n: t["message_count"] for n, t in topics.items()}
    with AnyReader([tmp_path / "bag"], default_typestore=ts) as reader:
        for connection, t, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            if hasattr(msg, "header"):  # every stamped message carries its step's time
                assert msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == t
                if connection.msgtype == T.POINT_TYPE:
                    assert msg.header.frame_id == T.BASE_FRAME
                else:
                    assert msg.encoding == "rgb8" and msg.header.frame_id in ("top", "front")
