"""A killed split recording: readable to its last complete step by ``bag info``, ``bag recover`` and an
independent MCAP reader (the ``mcap`` package), even when the kill left an empty last file; chunks end at
step boundaries; split files have the requested size on disk."""

from __future__ import annotations

import signal
import subprocess
import sys
from collections import defaultdict
from itertools import islice
from pathlib import Path

import numpy as np
import pytest
from mcap.exceptions import McapError
from mcap.records import Channel, Chunk, Message
from mcap.stream_reader import StreamReader

from sslrl.cli import main
from sslrl.recording import topics as T
from sslrl.recording.info import summarize
from sslrl.recording.reader import _split_index
from sslrl.recording.recover import recover_bag
from sslrl.recording.storage import BagWriter
from tests.recording import kill_writer as W

REPO = Path(__file__).resolve().parents[2]
SPLIT = int(0.05 * 2**20)  # kill_writer's split size


def read_with_mcap(path: Path, emit_chunks: bool = False) -> tuple[list, bool]:
    """Every record the mcap package reads from one file, and whether the file ended cleanly."""
    records = []
    with open(path, "rb") as fh:
        try:
            for record in StreamReader(fh, emit_chunks=emit_chunks, validate_crcs=True).records:
                records.append(record)
        except (McapError, EOFError, ValueError):  # the file a SIGKILL cut short
            return records, False
    return records, True


def mcap_steps(bag: Path) -> dict[int, set[str]]:
    """log time -> topics, over every file of the bag, as the mcap package reads them."""
    steps: dict[int, set[str]] = defaultdict(set)
    for path in sorted(bag.glob("*.mcap"), key=_split_index):
        channels = {}
        for record in read_with_mcap(path)[0]:
            if isinstance(record, Channel):
                channels[record.id] = record.topic
            elif isinstance(record, Message) and channels[record.channel_id] != T.META:
                steps[record.log_time].add(channels[record.channel_id])
    return steps


@pytest.fixture
def killed_split_bag(tmp_path) -> Path:
    bag = tmp_path / "bag"
    proc = subprocess.Popen([sys.executable, "-m", "tests.recording.kill_writer", str(bag)], cwd=REPO,
                            stdout=subprocess.PIPE, text=True)
    try:
        assert list(islice(proc.stdout, 40))[-1].strip() == "episode 40"
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=60)
    files = sorted(bag.glob("*.mcap"), key=_split_index)
    assert not (bag / "metadata.yaml").exists() and len(files) >= 3
    # What a kill right after a split leaves: the next file, created and still empty.
    (bag / f"bag_{_split_index(files[-1])[0] + 1}.mcap").touch()
    return bag


def test_a_killed_split_bag_reads_to_its_last_complete_step(killed_split_bag, tmp_path, capsys):
    bag = killed_split_bag
    files = sorted(bag.glob("*.mcap"), key=_split_index)
    assert files[-1].stat().st_size == 0

    summary = summarize(bag)
    assert summary.recovered and summary.transitions >= 40 * W.LENGTH
    assert all(e.length == W.LENGTH for e in summary.episodes[:-1])

    # The independent reader: closed files read whole, the cut one up to its last chunk, and every step it
    # sees is complete (camera images, action and reward; or a reset's images).
    for path in files[:-2]:
        assert read_with_mcap(path)[1], f"{path} is a closed split file"
    steps = mcap_steps(bag)
    cameras = {T.image_topic(c) for c in summary.cameras}
    for topics in steps.values():
        assert cameras <= topics and (T.EPISODE in topics or {T.ACTION, T.REWARD} <= topics), topics
    resets = sum(1 for topics in steps.values() if T.ACTION not in topics)
    assert len(steps) - resets == summary.transitions and resets == len(summary.episodes)

    # info and recover agree on what there is and on what to do
    assert main(["bag", "info", str(bag)]) == 0
    out = capsys.readouterr().out
    assert f"`sslrl bag recover {bag} NEW_BAG`" in out and f"Transitions:  {summary.transitions}" in out
    fixed = tmp_path / "fixed"
    assert main(["bag", "recover", str(bag), str(fixed)]) == 0
    out = capsys.readouterr().out
    assert f"recovered {summary.transitions} transitions in {len(summary.episodes)} episodes" in out
    again = summarize(fixed)
    assert not again.recovered and again.transitions == summary.transitions
    assert [e.episode_return for e in again.episodes] == [e.episode_return for e in summary.episodes]
    # a closed, whole bag needs no recovery: one line, exit 2
    assert main(["bag", "recover", str(fixed), str(tmp_path / "again")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "was closed properly and reads whole: it needs no recovery" in err[0]


def test_a_closed_bag_with_a_truncated_file_is_recovered(killed_split_bag, tmp_path):
    fixed = tmp_path / "fixed"
    recover_bag(killed_split_bag, fixed)
    files = sorted(fixed.glob("*.mcap"), key=_split_index)
    files[0].write_bytes(files[0].read_bytes()[:-100])  # cut the footer off a closed bag's file
    with pytest.raises(ValueError, match="truncated; `sslrl bag recover BAG NEW_BAG`"):
        summarize(fixed)
    transitions = recover_bag(fixed, tmp_path / "again")  # what info suggested now works
    assert transitions > 0 and summarize(tmp_path / "again").transitions <= summarize(killed_split_bag).transitions


def test_split_files_have_the_requested_size_on_disk(killed_split_bag):
    closed = sorted(killed_split_bag.glob("*.mcap"), key=_split_index)[:-2]
    for path in closed:
        size = path.stat().st_size
        assert SPLIT <= size < SPLIT * 1.15, (path.name, size)


def test_chunks_end_at_step_boundaries_even_past_one_mebibyte(tmp_path):
    """rosbags' writer closes a chunk past 1 MiB in the middle of a write; ours waits for the step's end."""
    writer = BagWriter(tmp_path / "bag")
    writer.add_topic("/a", T.STRING_TYPE, T.STREAM_QOS)
    ts = T.typestore()
    rng = np.random.default_rng(0)
    for step in range(12):  # 3 messages of 300 kB a step: rosbags would cut most steps in two
        for _ in range(3):
            text = rng.integers(97, 123, 300_000, dtype=np.uint8).tobytes().decode()
            writer.write("/a", 10**9 + step, ts.serialize_cdr(ts.types[T.STRING_TYPE](data=text), T.STRING_TYPE))
        writer.end_step()
    writer.close()
    chunks = [r for r in read_with_mcap(tmp_path / "bag" / "bag_0.mcap", emit_chunks=True)[0] if isinstance(r, Chunk)]
    assert len(chunks) >= 3
    spans = [(c.message_start_time, c.message_end_time) for c in chunks]
    assert all(a[1] < b[0] for a, b in zip(spans, spans[1:], strict=False))  # no step in two chunks
