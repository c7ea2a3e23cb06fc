"""GPU rendering is chosen automatically: EGL, on the CUDA device the process was given."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from sim_twin.gl import configure_gl, egl_device_id


@pytest.mark.parametrize(("visible", "device"), [
    (None, "0"), ("0", "0"), ("3", "3"), (" 2 ", "2"), ("0,1", "0"),
    ("2,3", None),  # dm_control and MuJoCo would read "2" differently: leave the choice to them
    ("", None), ("-1", None), ("GPU-8a9b1c2d-0000", None), ("MIG-1234", None),
])
def test_egl_device_follows_cuda_visible_devices(visible, device):
    assert egl_device_id(visible) == device


def test_configure_fills_in_only_what_is_unset():
    env: dict[str, str] = {}
    assert configure_gl(env, gpu_present=False) == {"MUJOCO_GL": "egl"} and env == {"MUJOCO_GL": "egl"}
    env = {"CUDA_VISIBLE_DEVICES": "5"}
    assert configure_gl(env, gpu_present=True) == {"MUJOCO_GL": "egl", "MUJOCO_EGL_DEVICE_ID": "5"}
    env = {"MUJOCO_GL": "osmesa", "CUDA_VISIBLE_DEVICES": "5"}  # the user's choice stands
    assert configure_gl(env, gpu_present=True) == {} and "MUJOCO_EGL_DEVICE_ID" not in env
    env = {"MUJOCO_EGL_DEVICE_ID": "1"}
    assert configure_gl(env, gpu_present=True) == {"MUJOCO_GL": "egl"} and env["MUJOCO_EGL_DEVICE_ID"] == "1"


def test_importing_sim_twin_configures_gl_before_mujoco_loads():
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "MUJOCO_EGL_DEVICE_ID")}
    code = ("import sys, os; import sim_twin; from sim_twin.gl import egl_device_id, nvidia_gpu_present; "
            "want = egl_device_id(os.environ.get('CUDA_VISIBLE_DEVICES')) if nvidia_gpu_present() else None; "
            "print(os.environ['MUJOCO_GL'], 'mujoco' in sys.modules, os.environ.get('MUJOCO_EGL_DEVICE_ID') == want)")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True,
                         timeout=120).stdout.split()
    assert out == ["egl", "True", "True"]
