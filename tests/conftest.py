"""Suite-wide environment: headless GL, one torch thread, ROS confined to this machine."""

from __future__ import annotations

import os
import tempfile

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", str(20 + os.getpid() % 80))
if os.environ.get("PYTEST_XDIST_WORKER", "").startswith("gw"):  # `make test-fast` runs two workers: one domain
    # each (the one given, then the next ones), so the workers' nodes never see each other
    os.environ["ROS_DOMAIN_ID"] = str((int(os.environ["ROS_DOMAIN_ID"]) + int(os.environ["PYTEST_XDIST_WORKER"][2:]))
                                      % 100)
os.environ.setdefault("ROS_LOG_DIR", tempfile.mkdtemp(prefix="sslrl-roslog-"))
# Shared memory for large frames and UDP on 127.0.0.1 only: no test traffic can leave the loopback interface.
os.environ.setdefault("FASTRTPS_DEFAULT_PROFILES_FILE",
                      os.path.join(os.path.dirname(__file__), "..", "config", "ros", "fastdds_localhost.xml"))

import torch  # noqa: E402

torch.set_num_threads(1)
