"""Metrics to JSON lines and TensorBoard scalars, safe to reopen after a resume."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any


def _jsonable(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return value


class RunLogger:
    """One JSONL file per stream (``train``, ``eval``) plus a TensorBoard event file under ``tb/``."""

    def __init__(self, out_dir: Path, resume_step: int | None = None, tensorboard: bool = True) -> None:
        self.out_dir = Path(out_dir)
        self.out_dir.mkdir(parents=True, exist_ok=True)
        if resume_step is not None:
            for path in self.out_dir.glob("*.jsonl"):
                truncate_jsonl(path, resume_step)
        self._writer = None
        if tensorboard:
            from torch.utils.tensorboard import SummaryWriter

            self._writer = SummaryWriter(str(self.out_dir / "tb"), purge_step=resume_step)

    def log(self, stream: str, record: dict[str, Any]) -> None:
        step = int(record["step"])
        with open(self.out_dir / f"{stream}.jsonl", "a") as fh:
            fh.write(json.dumps({k: _jsonable(v) for k, v in record.items()}) + "\n")
        if self._writer is not None:
            for key, value in record.items():
                if key != "step" and isinstance(value, int | float) and not isinstance(value, bool):
                    tag = key if "/" in key else f"{stream}/{key}"
                    self._writer.add_scalar(tag, value, step)

    def flush(self) -> None:
        if self._writer is not None:
            self._writer.flush()

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()


def truncate_jsonl(path: Path, max_step: int) -> None:
    """Drop records written after ``max_step`` (and a torn last line left by a kill)."""
    kept = []
    for line in path.read_text().splitlines():
        try:
            record = json.loads(line)
        except json.JSONDecodeError:
            continue
        if int(record.get("step", 0)) <= max_step:
            kept.append(line)
    path.write_text("".join(f"{line}\n" for line in kept))


def read_jsonl(path: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in Path(path).read_text().splitlines() if line.strip()]
