"""Suite-wide environment: headless GL, one torch thread, ROS confined to this machine."""

from __future__ import annotations

import os
import tempfile

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", str(20 + os.getpid() % 80))
os.environ.setdefault("ROS_LOG_DIR", tempfile.mkdtemp(prefix="sslrl-roslog-"))

import torch  # noqa: E402

torch.set_num_threads(1)
