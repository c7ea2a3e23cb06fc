"""Checkpoints: one atomic unit of files with a manifest of sizes and checksums.

A run directory holds ``ckpt/step-<env steps>/`` directories and a ``ckpt/latest`` symlink to the newest
complete one. A checkpoint is written into a fresh ``ckpt/.tmp-*`` directory; its ``MANIFEST.json`` (size and
sha256 of every file) is written last; then the directory is renamed into place and ``latest`` is switched
with one ``os.replace`` of a symlink. The previous checkpoint is removed only after the switch, so a kill or a
full disk at any moment leaves exactly one complete checkpoint: the old one or the new one. Loading verifies
sizes and checksums, so a torn or corrupt file is refused instead of resumed. ``checkpoint.pt`` and
``replay.npz`` at the top of the run directory are relative symlinks through ``ckpt/latest`` for tools that
read one file.

State files hold tensors, numbers and strings, never pickled objects, and load with ``weights_only``.
"""

from __future__ import annotations

import errno
import hashlib
import io
import json
import os
import pickle
import shutil
import tempfile
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from sslrl_core.errors import CheckpointError, DiskFullError

CKPT_DIR = "ckpt"
LATEST = "latest"
MANIFEST = "MANIFEST.json"
MANIFEST_FORMAT = 1
STATE = "checkpoint.pt"
REPLAY = "replay.npz"
TOP_LEVEL_LINKS = (STATE, REPLAY)
"""Files of the latest checkpoint that also appear at the top of the run directory (as symlinks)."""


def to_plain(value: Any) -> Any:
    """numpy arrays and scalars inside RNG states -> tagged plain containers that weights_only accepts."""
    if isinstance(value, np.ndarray):
        return {"__ndarray__": torch.from_numpy(np.ascontiguousarray(value)), "dtype": str(value.dtype)}
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, dict):
        return {k: to_plain(v) for k, v in value.items()}
    if isinstance(value, tuple):
        return {"__tuple__": [to_plain(v) for v in value]}
    if isinstance(value, list):
        return [to_plain(v) for v in value]
    return value


def from_plain(value: Any) -> Any:
    if isinstance(value, dict):
        if "__ndarray__" in value:
            return value["__ndarray__"].numpy().astype(value["dtype"])
        if "__tuple__" in value:
            return tuple(from_plain(v) for v in value["__tuple__"])
        return {k: from_plain(v) for k, v in value.items()}
    if isinstance(value, list):
        return [from_plain(v) for v in value]
    return value


# --- writing -----------------------------------------------------------------------------------------------
FileWriter = Callable[[Path], None]
"""Writes one file of a checkpoint at the given path."""


def state_writer(state: dict[str, Any]) -> FileWriter:
    """A writer of a torch state dict (serialised once in memory, so its exact size is known up front)."""
    buffer = io.BytesIO()
    torch.save(state, buffer)
    data = buffer.getvalue()

    def write(path: Path) -> None:
        with open(path, "wb") as fh:
            fh.write(data)

    write.size = len(data)  # type: ignore[attr-defined]
    return write


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        while chunk := fh.read(1 << 22):
            digest.update(chunk)
    return digest.hexdigest()


def _megabytes(n: float) -> str:
    return f"{n / 1e6:.1f} MB"


def _checkpoint_bytes(ckpt: Path | None) -> int:
    if ckpt is None:
        return 0
    try:
        manifest = json.loads((ckpt / MANIFEST).read_text())
        return sum(int(entry["size"]) for entry in manifest["files"].values())
    except (OSError, ValueError, KeyError, TypeError):
        return 0


def _disk_full(root: Path, needed: int) -> DiskFullError:
    free = shutil.disk_usage(root).free
    return DiskFullError(errno.ENOSPC, f"no space left on the device of {root} for a checkpoint: it needs about "
                         f"{_megabytes(needed)}, {_megabytes(free)} free; the previous checkpoint is kept; free "
                         "space and resume with --resume")


def write_checkpoint(run_dir: str | Path, step: int, writers: dict[str, FileWriter]) -> Path:
    """Write one checkpoint (file name -> writer) and make it the latest; returns its directory.

    On any failure (a full disk, a kill, an exception) the previous checkpoint stays the latest and no
    partial directory is left behind (a kill's leftovers are removed by ``clean_checkpoints``).
    """
    root = Path(run_dir) / CKPT_DIR
    root.mkdir(parents=True, exist_ok=True)
    # The previous checkpoint stays until the new one is complete, so the new one needs room beside it. Sizes
    # known up front (the state) are checked before writing; the rest fails with ENOSPC while writing.
    known = sum(getattr(w, "size", 0) for w in writers.values())
    estimate = max(known, _checkpoint_bytes(latest_checkpoint(run_dir)))
    if shutil.disk_usage(root).free < known:
        raise _disk_full(root, estimate)
    tmp = Path(tempfile.mkdtemp(prefix=".tmp-", dir=root))
    os.chmod(tmp, 0o755)
    try:
        files = {}
        for name, write in writers.items():
            path = tmp / name
            write(path)
            with open(path, "rb+") as fh:
                os.fsync(fh.fileno())
            files[name] = {"size": path.stat().st_size, "sha256": _sha256(path)}
        manifest = {"format": MANIFEST_FORMAT, "step": int(step), "files": files}
        with open(tmp / MANIFEST, "w") as fh:
            json.dump(manifest, fh, indent=1)
            fh.flush()
            os.fsync(fh.fileno())
        _fsync_dir(tmp)
        final = root / f"step-{int(step):09d}"
        suffix = 1
        while final.exists():  # a second checkpoint at the same step (the final one after an evaluation)
            suffix += 1
            final = root / f"step-{int(step):09d}-{suffix}"
        os.rename(tmp, final)
        link_tmp = root / f".latest-{os.getpid()}"
        link_tmp.unlink(missing_ok=True)
        os.symlink(final.name, link_tmp)
        os.replace(link_tmp, root / LATEST)  # the switch: one rename
        _fsync_dir(root)
    except OSError as exc:
        if exc.errno in (errno.ENOSPC, errno.EDQUOT):
            written = sum(p.stat().st_size for p in tmp.rglob("*") if p.is_file()) if tmp.exists() else 0
            shutil.rmtree(tmp, ignore_errors=True)
            raise _disk_full(root, max(estimate, written)) from None
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    for old in root.iterdir():  # only now is the previous checkpoint redundant
        if old.name.startswith("step-") and old != final:
            shutil.rmtree(old, ignore_errors=True)
    _link_top_level(Path(run_dir))
    return final


def _link_top_level(run_dir: Path) -> None:
    for name in TOP_LEVEL_LINKS:
        link = run_dir / name
        target = f"{CKPT_DIR}/{LATEST}/{name}"
        if link.is_symlink() and os.readlink(link) == target:
            continue
        tmp = run_dir / f".{name}.link"
        tmp.unlink(missing_ok=True)
        os.symlink(target, tmp)
        os.replace(tmp, link)  # also replaces an old-format regular file


def clean_checkpoints(run_dir: str | Path) -> None:
    """Remove what a killed write left behind: temp directories, checkpoints that never became the latest
    (a kill between the rename and the switch) or that a kill kept after the switch, old-format temp files."""
    run_dir = Path(run_dir)
    root = run_dir / CKPT_DIR
    latest = latest_checkpoint(run_dir)
    if root.is_dir():
        for entry in root.iterdir():
            if entry.name.startswith(".tmp-") or (entry.name.startswith("step-") and entry != latest):
                shutil.rmtree(entry, ignore_errors=True)
            elif entry.name.startswith(".latest-"):
                entry.unlink(missing_ok=True)
    for name in ("checkpoint.pt.tmp", "replay.npz.tmp", ".checkpoint.pt.link", ".replay.npz.link"):
        (run_dir / name).unlink(missing_ok=True)


def drop_file(run_dir: str | Path, name: str) -> None:
    """Remove one file (e.g. the replay buffer of a finished run) from the latest checkpoint: the manifest is
    rewritten first, so a kill in between leaves only an unlisted file."""
    ckpt = latest_checkpoint(run_dir)
    if ckpt is None or not (ckpt / name).exists():
        return
    manifest = read_manifest(ckpt)
    manifest["files"].pop(name, None)
    tmp = ckpt / f".{MANIFEST}.tmp"
    tmp.write_text(json.dumps(manifest, indent=1))
    os.replace(tmp, ckpt / MANIFEST)
    (ckpt / name).unlink()


# --- reading -----------------------------------------------------------------------------------------------
def latest_checkpoint(run_dir: str | Path) -> Path | None:
    """The directory of the run's latest complete checkpoint, or None."""
    link = Path(run_dir) / CKPT_DIR / LATEST
    if not link.is_symlink():
        return None
    target = Path(run_dir) / CKPT_DIR / os.readlink(link)
    return target if target.is_dir() else None


def legacy_checkpoint(run_dir: str | Path) -> Path | None:
    """An old-format run's ``checkpoint.pt`` (a plain file written before checkpoints had manifests)."""
    path = Path(run_dir) / STATE
    return path if path.is_file() and not path.is_symlink() else None


def has_checkpoint(run_dir: str | Path) -> bool:
    return latest_checkpoint(run_dir) is not None or legacy_checkpoint(run_dir) is not None


def read_manifest(ckpt: Path) -> dict[str, Any]:
    path = ckpt / MANIFEST
    try:
        manifest = json.loads(path.read_text())
    except FileNotFoundError:
        raise CheckpointError(f"{ckpt}: incomplete checkpoint (no {MANIFEST})") from None
    except (OSError, ValueError) as exc:
        raise CheckpointError(f"{path}: unreadable checkpoint manifest ({exc})") from None
    if not isinstance(manifest, dict) or manifest.get("format") != MANIFEST_FORMAT or "files" not in manifest:
        raise CheckpointError(f"{path}: not a checkpoint manifest of format {MANIFEST_FORMAT}")
    return manifest


def verify_file(ckpt: Path, name: str, manifest: dict[str, Any] | None = None) -> Path:
    """Check one file of a checkpoint against its manifest; returns its path."""
    manifest = manifest or read_manifest(ckpt)
    entry = manifest["files"].get(name)
    path = ckpt / name
    if entry is None:
        raise CheckpointError(f"{path}: not part of the checkpoint (its manifest does not list it)")
    try:
        size = path.stat().st_size
    except FileNotFoundError:
        raise CheckpointError(f"{path}: missing from the checkpoint") from None
    if size != entry["size"]:
        raise CheckpointError(f"{path}: {size} bytes, the checkpoint's manifest says {entry['size']}: the file is "
                              "truncated or was replaced; the checkpoint cannot be used")
    if _sha256(path) != entry["sha256"]:
        raise CheckpointError(f"{path}: checksum mismatch, the file is corrupt; the checkpoint cannot be used")
    return path


def verify_checkpoint(ckpt: Path) -> dict[str, Any]:
    """Verify every file of a checkpoint; returns its manifest."""
    manifest = read_manifest(ckpt)
    for name in manifest["files"]:
        verify_file(ckpt, name, manifest)
    return manifest


def read_state(path: Path) -> dict[str, Any]:
    """torch.load a state file, every failure of a foreign or damaged file as one CheckpointError."""
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise CheckpointError(f"{path}: no such checkpoint file") from None
    except (OSError, RuntimeError, EOFError, pickle.UnpicklingError, zipfile.BadZipFile, ValueError,
            KeyError, IndexError) as exc:
        detail = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise CheckpointError(f"{path}: not a readable checkpoint ({detail})") from None
    if not isinstance(state, dict):
        raise CheckpointError(f"{path}: not a checkpoint (holds a {type(state).__name__}, not a state dict)")
    return state


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    """The state dict of a checkpoint, verified against its manifest. ``path`` is a run directory, a
    checkpoint directory, or a ``checkpoint.pt`` (also the top-level symlink, or an old-format file)."""
    path = Path(path)
    if path.is_dir():
        if (path / MANIFEST).exists():
            return read_state(verify_file(path, STATE))
        ckpt = latest_checkpoint(path)
        if ckpt is not None:
            return read_state(verify_file(ckpt, STATE))
        legacy = legacy_checkpoint(path)
        if legacy is None:
            raise CheckpointError(f"{path}: holds no checkpoint")
        return read_state(legacy)
    real = Path(os.path.realpath(path))
    if (real.parent / MANIFEST).exists():
        return read_state(verify_file(real.parent, real.name))
    return read_state(real)
