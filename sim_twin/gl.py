"""Which OpenGL MuJoCo renders with: EGL, and on a host with an NVIDIA GPU the GPU this process was given.

``configure_gl()`` runs when ``sim_twin`` is imported, before anything imports ``mujoco`` or dm_control
(both read these variables once, at import or at their first GL context). It only fills in what the user
left unset:

- ``MUJOCO_GL=egl`` (headless; on a CPU host that is Mesa's llvmpipe).
- ``MUJOCO_EGL_DEVICE_ID``, when an NVIDIA GPU is present: the CUDA device the process was given (the
  first entry of ``CUDA_VISIBLE_DEVICES``, 0 when that is unset), so that rendering runs on the same card
  as the learner rather than on GPU 0 of a shared box. dm_control reads the id as an index into EGL's
  device list and MuJoCo's own renderer as a visible-device index or a CUDA id; the two agree when one
  device is visible or the id is 0, and otherwise the variable is left unset (both then pick a GPU
  themselves). ``CUDA_VISIBLE_DEVICES`` that hides every GPU, or names GPUs by UUID, also leaves it unset.
"""

from __future__ import annotations

import os
from collections.abc import MutableMapping
from pathlib import Path


def nvidia_gpu_present() -> bool:
    """An NVIDIA driver with at least one GPU (no CUDA or torch import needed)."""
    gpus = Path("/proc/driver/nvidia/gpus")
    return (gpus.is_dir() and any(gpus.iterdir())) or Path("/dev/nvidia0").exists()


def egl_device_id(cuda_visible_devices: str | None) -> str | None:
    """The MUJOCO_EGL_DEVICE_ID for a process given these CUDA devices, or None where it would be ambiguous."""
    if cuda_visible_devices is None:
        return "0"
    entries = [e.strip() for e in cuda_visible_devices.split(",") if e.strip()]
    if not entries or not entries[0].isdigit():  # "", "-1", or GPU-/MIG- UUIDs
        return None
    if len(entries) > 1 and entries[0] != "0":
        return None
    return entries[0]


def configure_gl(environ: MutableMapping[str, str] | None = None, gpu_present: bool | None = None) -> dict[str, str]:
    """Fill in MUJOCO_GL and MUJOCO_EGL_DEVICE_ID where unset; returns what it set."""
    environ = os.environ if environ is None else environ
    changed: dict[str, str] = {}
    if "MUJOCO_GL" not in environ:
        environ["MUJOCO_GL"] = changed["MUJOCO_GL"] = "egl"
    if environ["MUJOCO_GL"] != "egl" or "MUJOCO_EGL_DEVICE_ID" in environ:
        return changed
    if gpu_present is None:
        gpu_present = nvidia_gpu_present()
    device = egl_device_id(environ.get("CUDA_VISIBLE_DEVICES")) if gpu_present else None
    if device is not None:
        environ["MUJOCO_EGL_DEVICE_ID"] = changed["MUJOCO_EGL_DEVICE_ID"] = device
    return changed
