"""One tiny recorded DMControl run shared by the tests that need a real bag."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from tests.recording.helpers import TINY_TRAIN

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def recorded_run(tmp_path_factory) -> tuple[Path, Path]:
    """(run directory, bag) of `sslrl train --record-bag` for 400 env steps (two episodes)."""
    root = tmp_path_factory.mktemp("recorded")
    subprocess.run([sys.executable, "-m", "sslrl", "train", *TINY_TRAIN, "--agent", "sac-aug-100", "--steps", "400",
                    "--out", str(root / "run"), "--record-bag", str(root / "bag"), "--bag-split-mb", "0.02"],
                   cwd=REPO, check=True, timeout=300, capture_output=True)
    return root / "run", root / "bag"
