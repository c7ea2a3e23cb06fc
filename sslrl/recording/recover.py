"""``sslrl bag recover``: turn a killed recording into a closed bag that ``ros2 bag info/play`` accept.

A killed writer leaves MCAP files without footer or index (the last one maybe empty) and no metadata.yaml; a
closed bag may have a file cut short later (a copy that stopped, a full disk). Everything up to the last
complete step is copied, bytes unchanged, into a new bag written like any recording. ``sslrl bag info`` reads
the same steps: both count the same transitions and episodes.
"""

from __future__ import annotations

from pathlib import Path

from sslrl.recording import topics as T
from sslrl.recording.reader import BagError, iter_steps, open_bag
from sslrl.recording.storage import BagWriter


def recover_bag(src: str | Path, dst: str | Path, split_size_mb: float = 0.0) -> int:
    """Copy the readable steps of ``src`` into a new bag ``dst``; returns the number of steps copied."""
    source = open_bag(src)
    if not source.recovered:
        try:  # a closed bag needs recovery only when one of its files is cut short or damaged
            for _ in iter_steps(source, decode_images=False):
                pass
        except BagError:
            source = open_bag(src, lenient=True)
        else:
            raise BagError(f"{source.path} was closed properly and reads whole: it needs no recovery")
    last_complete, steps = None, 0
    for step in iter_steps(source, decode_images=False):
        last_complete, steps = step.stamp, steps + 1
    if last_complete is None:
        raise BagError(f"{source.path}: no complete step to recover")
    meta = source.meta
    ts = T.typestore()
    meta_bytes = ts.serialize_cdr(ts.types[T.STRING_TYPE](data=meta.to_json()), T.STRING_TYPE)
    writer = BagWriter(dst, split_bytes=int(split_size_mb * 2**20),
                       custom_data={"sslrl.format": T.FORMAT, "sslrl.meta": meta.to_json(),
                                    "sslrl.recovered_from": str(source.path)})
    writer.on_new_file = lambda t: writer.write(T.META, t, meta_bytes)
    writer.add_topic(T.META, T.STRING_TYPE, T.LATCHED_QOS)
    stamp = None
    for channel, t, data in source.messages():
        if channel.topic == T.META or t > last_complete:
            continue  # the self-description is rewritten per file; a step cut in half is dropped
        if channel.topic not in writer.connections:
            writer.add_topic(channel.topic, channel.msgtype, T.STREAM_QOS)
        if stamp is not None and t != stamp:
            writer.end_step()
        writer.write(channel.topic, t, data)
        stamp = t
    writer.close()
    return steps
