"""Bytes that cross the link: a JSON header and named numpy arrays, without pickle (a message from the network
must not be able to run code on the host that reads it)."""

from __future__ import annotations

import json
import struct
from typing import Any

import numpy as np

MAGIC = b"SSLRL-WIRE-1\n"
_ALLOWED = {np.dtype(t).str for t in (np.uint8, np.float16, np.float32, np.float64, np.int64, np.bool_)}


class WireError(ValueError):
    """Bytes that are not a message of this format (truncated, corrupt, another program's)."""


def pack(header: dict[str, Any], arrays: dict[str, np.ndarray] | None = None) -> bytes:
    index, blobs, offset = [], [], 0
    for name, array in (arrays or {}).items():
        array = np.ascontiguousarray(array)
        if array.dtype.str not in _ALLOWED:
            raise ValueError(f"wire: array {name!r} has dtype {array.dtype}, not one of the link's dtypes")
        index.append({"name": name, "dtype": array.dtype.str, "shape": list(array.shape), "offset": offset})
        blobs.append(array.tobytes())
        offset += array.nbytes
    head = json.dumps({"header": header, "arrays": index}).encode()
    return b"".join((MAGIC, struct.pack("<I", len(head)), head, *blobs))


def unpack(data: bytes | bytearray | memoryview) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """(header, arrays) of ``pack``'s bytes; a WireError names what is wrong. The arrays are read-only views."""
    view = memoryview(data).cast("B")
    start = len(MAGIC) + 4
    if len(view) < start or bytes(view[:len(MAGIC)]) != MAGIC:
        raise WireError(f"not an sslrl link message ({len(view)} bytes without the {MAGIC[:-1].decode()} mark)")
    (head_len,) = struct.unpack("<I", view[len(MAGIC):start])
    if start + head_len > len(view):
        raise WireError(f"truncated link message: a {head_len}-byte header in {len(view)} bytes")
    try:
        head = json.loads(bytes(view[start:start + head_len]))
        header, index = head["header"], head["arrays"]
    except (ValueError, KeyError, TypeError) as exc:
        raise WireError(f"corrupt link message header ({exc})") from None
    body = view[start + head_len:]
    arrays = {}
    for entry in index:
        try:
            dtype = np.dtype(entry["dtype"])
            shape = tuple(int(v) for v in entry["shape"])
            offset = int(entry["offset"])
            name = str(entry["name"])
        except (KeyError, TypeError, ValueError) as exc:
            raise WireError(f"corrupt link message array entry ({exc})") from None
        if dtype.str not in _ALLOWED or any(v < 0 for v in shape):
            raise WireError(f"link message array {name!r}: dtype {dtype} shape {shape} not allowed")
        nbytes = int(np.prod(shape, dtype=np.int64)) * dtype.itemsize
        if offset < 0 or offset + nbytes > len(body):
            raise WireError(f"truncated link message: array {name!r} needs bytes {offset}..{offset + nbytes} of "
                            f"{len(body)}")
        arrays[name] = np.frombuffer(body[offset:offset + nbytes], dtype=dtype).reshape(shape)
    return header, arrays
