"""Corrupt, truncated and foreign bags give clear errors, in the library and on the command line."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer

from sslrl.cli import main
from sslrl.recording import topics as T
from sslrl.recording.reader import BagError, load_bag
from tests.recording.helpers import record, synthetic_events


@pytest.fixture
def good_bag(tmp_path) -> Path:
    events = synthetic_events(3, (3, 8, 8), 1, 1, [30, 30], ["truncated", "truncated"], with_info=False)
    record(tmp_path / "good", events, (3, 8, 8), 1, 1, chunk_size_kb=1)
    return tmp_path / "good"


def _foreign(path: Path, storage: StoragePlugin = StoragePlugin.MCAP) -> Path:
    ts = T.typestore()
    with Writer(path, version=9, storage_plugin=storage) as writer:
        connection = writer.add_connection("/chatter", T.STRING_TYPE, typestore=ts)
        for i in range(3):
            writer.write(connection, 10 + i, ts.serialize_cdr(ts.types[T.STRING_TYPE](data=f"hi {i}"), T.STRING_TYPE))
    return path


def test_garbage_mcap_is_reported(tmp_path, good_bag):
    (mcap,) = good_bag.glob("*.mcap")
    mcap.write_bytes(np.random.default_rng(0).integers(0, 256, 4096, dtype=np.uint8).tobytes())
    with pytest.raises(BagError, match="not an MCAP file"):
        load_bag(good_bag)
    (good_bag / "metadata.yaml").unlink()  # also without metadata (the recovery path)
    with pytest.raises(BagError, match="not an MCAP file"):
        load_bag(good_bag)


def test_truncated_closed_bag_is_reported_and_recoverable(tmp_path, good_bag):
    (mcap,) = good_bag.glob("*.mcap")
    data = mcap.read_bytes()
    mcap.write_bytes(data[: len(data) // 2])
    with pytest.raises(BagError, match="truncated.*sslrl bag recover"):
        load_bag(good_bag)
    (good_bag / "metadata.yaml").unlink()  # what a killed writer leaves: readable up to the last chunk
    loaded = load_bag(good_bag)
    assert loaded.recovered and 0 < len(loaded.buffer) < 60


def test_corrupt_chunk_is_reported(good_bag):
    (mcap,) = good_bag.glob("*.mcap")
    data = bytearray(mcap.read_bytes())
    start = data.index(b"zstd") + 4 + 8  # first chunk's compressed payload
    data[start:start + 32] = bytes(32)
    mcap.write_bytes(bytes(data))
    with pytest.raises(BagError, match="corrupt"):
        load_bag(good_bag)


def test_foreign_bags_are_reported(tmp_path):
    with pytest.raises(BagError, match="not an sslrl transition recording.*/chatter"):
        load_bag(_foreign(tmp_path / "foreign"))
    bare = tmp_path / "bare"
    bare.mkdir()
    shutil.copy(next((tmp_path / "foreign").glob("*.mcap")), bare / "x.mcap")
    with pytest.raises(BagError, match="does not start with /sslrl/meta"):
        load_bag(bare)
    with pytest.raises(BagError, match="storage 'sqlite3'"):
        load_bag(_foreign(tmp_path / "sqlite", StoragePlugin.SQLITE3))
    with pytest.raises(BagError, match="does not exist"):
        load_bag(tmp_path / "nothing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(BagError, match="no metadata.yaml and no .mcap files"):
        load_bag(tmp_path / "empty")


def test_cli_reports_a_bad_bag_and_exits_2(tmp_path, capsys):
    assert main(["bag", "info", str(_foreign(tmp_path / "f"))]) == 2
    err = capsys.readouterr().err
    assert "sslrl bag: error:" in err and "not an sslrl transition recording" in err
