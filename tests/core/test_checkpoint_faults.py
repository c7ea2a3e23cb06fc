"""Checkpoints survive kills, corruption and a full disk; bad input is one line and exit 2.

The error cases call ``sslrl.cli.main`` in this process (a subprocess would add nothing but start-up time);
the kill test kills real ``sslrl train`` processes with SIGKILL (tests/core/kill_harness.py).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from sslrl.cli import main
from sslrl_core.checkpoint import (
    CKPT_DIR,
    LATEST,
    MANIFEST,
    REPLAY,
    STATE,
    CheckpointError,
    latest_checkpoint,
    load_checkpoint,
    verify_checkpoint,
    write_checkpoint,
)
from sslrl_core.logger import read_jsonl

TINY = ["--env", "dmc:cartpole-swingup", "--env-arg", "time_limit=1", "--seed", "1", "--seed-steps", "20",
        "--batch-size", "8", "--image-size", "40", "--set", "rl_aug.out_size=32", "--set", "rl_aug.magnitude=40",
        "--set", "ssl_aug.out_size=32", "--set", "ssl_aug.magnitude=40", "--set", "hidden_dim=32",
        "--set", "encoder.num_filters=8", "--eval-every", "0", "--eval-episodes", "1", "--fast-render",
        "--threads", "1", "--quiet", "--replay-capacity", "1000"]
EP = 104
"""cartpole for 1 s: 13 agent steps at action repeat 8, 104 env steps an episode; no updates before agent step 20."""


def train(out: Path, steps: int, *extra: str) -> int:
    return main(["train", *TINY, "--steps", str(steps), "--out", str(out), *extra])


def one_line_error(capsys, code: int) -> str:
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1, err
    assert "Traceback" not in err
    return err


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("run") / "run"
    assert train(out, 2 * EP, "--checkpoint-every", str(EP)) == 0
    return out


def copy_run(run: Path, dest: Path) -> Path:
    shutil.copytree(run, dest, symlinks=True)
    return dest


# --- configuration and input ------------------------------------------------------------------------------
@pytest.mark.parametrize("args, message", [
    (["--steps", "-5"], "train option steps (--steps) must be >= 1, got -5"),
    (["--checkpoint-every", "0"], "train option checkpoint_every (--checkpoint-every) must be >= 1"),
    (["--eval-episodes", "0"], "train option eval_episodes (--eval-episodes) must be >= 1"),
    (["--image-size", "0"], "train option image_size (--image-size) must be >= 1"),
    (["--seed", "-1"], "train option seed (--seed) must be >= 0"),
    (["--set", "hidden_dim=-3"], "agent.hidden_dim must be in (0, inf], got -3"),
    (["--set", "critic_tau=2"], "agent.critic_tau must be in (0, 1], got 2"),
    (["--env-arg", "time_limt=2"], "--env-arg time_limt: not an option of dmc environments (known: camera_id, "
                                   "time_limit)"),
    (["--device", "gpu"], "--device 'gpu': not a device name"),
    (["--init-encoder", "/nonexistent/encoder.pt"], "--init-encoder /nonexistent/encoder.pt: no such file"),
])
def test_bad_options_are_one_line_and_exit_2(tmp_path, capsys, args, message):
    err = one_line_error(capsys, train(tmp_path / "x", EP, *args))
    assert message in err
    assert not (tmp_path / "x").exists()  # refused before anything was written


@pytest.mark.skipif(torch.cuda.is_available(), reason="needs a torch without CUDA")
def test_cuda_on_a_cpu_build_is_one_line(tmp_path, capsys):
    err = one_line_error(capsys, train(tmp_path / "x", EP, "--device", "cuda"))
    assert "--device cuda: " in err and "use --device cpu or auto" in err


@pytest.mark.parametrize("text, message", [
    ("encoder: [unclosed\nhidden_dim: 3\n", "not valid YAML"),
    ("- just\n- a list\n", "expected a mapping of agent fields, got a list"),
    ("hidden_dim: 32\nno_such_field: 1\n", "unknown key(s) ['no_such_field']"),
])
def test_a_malformed_agent_yaml_is_one_line(tmp_path, capsys, text, message):
    path = tmp_path / "agent.yaml"
    path.write_text(text)
    err = one_line_error(capsys, train(tmp_path / "x", EP, "--agent", str(path)))
    assert message in err


def test_a_bad_init_encoder_file_is_one_line(tmp_path, capsys, finished_run):
    junk = tmp_path / "junk.pt"
    junk.write_bytes(np.random.default_rng(0).bytes(4096))
    err = one_line_error(capsys, train(tmp_path / "a", EP, "--init-encoder", str(junk)))
    assert f"cannot read pre-trained encoder {junk}" in err and "weights_only" not in err
    assert not (tmp_path / "a").exists()  # no empty run directory holding only the lock
    pickled = tmp_path / "objects.pt"  # a torch file of Python objects: no advice to unpickle it anyway
    torch.save({"args": __import__("argparse").Namespace(a=1)}, pickled)
    err = one_line_error(capsys, train(tmp_path / "c", EP, "--init-encoder", str(pickled)))
    assert "it holds Python objects, not only tensors" in err and "weights_only" not in err
    # a checkpoint is a torch file too, but not an encoder
    err = one_line_error(capsys, train(tmp_path / "b", EP, "--init-encoder", str(finished_run / STATE)))
    assert "is not a pre-trained encoder file" in err


def test_a_binary_calibration_file_fails_its_check_and_keeps_the_others(tmp_path):
    from sslrl.bringup import doctor

    shutil.copy(doctor.ROOT / "config" / "calibration" / "twin_front.yaml", tmp_path / "twin_front.yaml")
    (tmp_path / "twin_top.yaml").write_bytes(np.random.default_rng(1).bytes(2048))
    top = doctor.check_calibration(tmp_path, "twin", "top")
    front = doctor.check_calibration(tmp_path, "twin", "front")
    assert not top.ok and str(tmp_path / "twin_top.yaml") in top.detail and "not a calibration file" in top.detail
    assert front.ok


# --- the checkpoint unit ----------------------------------------------------------------------------------
def test_the_checkpoint_is_one_verified_unit(finished_run):
    ckpt = latest_checkpoint(finished_run)
    assert ckpt is not None and ckpt.parent.name == CKPT_DIR and ckpt.name == f"step-{2 * EP:09d}"
    assert sorted(p.name for p in (finished_run / CKPT_DIR).iterdir()) == [LATEST, ckpt.name]  # old one removed
    manifest = verify_checkpoint(ckpt)
    assert set(manifest["files"]) == {STATE, REPLAY} and manifest["step"] == 2 * EP
    for name, entry in manifest["files"].items():
        assert (ckpt / name).stat().st_size == entry["size"]
    # the top-level names are the latest checkpoint's files
    assert (finished_run / STATE).resolve() == (ckpt / STATE).resolve()
    assert load_checkpoint(finished_run / STATE)["counters"]["env_steps"] == 2 * EP
    offsets = load_checkpoint(finished_run)["log_offsets"]
    assert offsets["train.jsonl"] == (finished_run / "train.jsonl").stat().st_size


@pytest.mark.parametrize("damage", ["flip", "truncate"])
@pytest.mark.parametrize("name", [STATE, REPLAY])
def test_a_damaged_checkpoint_is_refused(tmp_path, capsys, finished_run, damage, name):
    run = copy_run(finished_run, tmp_path / "run")
    path = latest_checkpoint(run) / name
    data = bytearray(path.read_bytes())
    if damage == "flip":
        data[len(data) // 2] ^= 0x01
    else:
        data = data[: len(data) // 2]
    path.write_bytes(bytes(data))
    err = one_line_error(capsys, train(run, 4 * EP, "--resume"))
    assert str(path) in err
    assert ("checksum mismatch" if damage == "flip" else "truncated") in err
    with pytest.raises(CheckpointError):
        verify_checkpoint(latest_checkpoint(run))


def _legacy(run: Path) -> Path:
    """The same run in the old layout: checkpoint.pt and replay.npz side by side, no manifest."""
    ckpt = latest_checkpoint(run)
    for name in (STATE, REPLAY):
        (run / name).unlink()
        shutil.copy(ckpt / name, run / name)
    shutil.rmtree(run / CKPT_DIR)
    return run


@pytest.mark.parametrize("damage, message", [
    ("half", "not a readable replay buffer"),  # BadZipFile
    ("zeros", "not a readable replay buffer"),  # a zeroed tail: BadZipFile or a CRC/EOF error
    ("crc", "not a readable replay buffer"),  # one flipped byte inside an array: CRC-32 or bad data
])
def test_a_damaged_old_format_replay_is_one_line(tmp_path, capsys, finished_run, damage, message):
    run = _legacy(copy_run(finished_run, tmp_path / "run"))
    path = run / REPLAY
    data = bytearray(path.read_bytes())
    if damage == "half":
        data = data[: len(data) // 2]
    elif damage == "zeros":
        data[len(data) // 3:] = bytes(len(data) - len(data) // 3)
    else:
        data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))
    code = train(run, 4 * EP, "--resume")
    err = capsys.readouterr().err.strip()
    if damage == "crc" and code == 0:  # the flipped byte landed in frame pixels: np.savez stores no CRC check
        pytest.skip("np.load does not check CRCs of stored members; this flip changed one pixel")
    assert code == 2 and len(err.splitlines()) == 1 and message in err and str(path) in err, err


def test_a_truncated_old_format_checkpoint_is_one_line(tmp_path, capsys, finished_run):
    run = _legacy(copy_run(finished_run, tmp_path / "run"))
    data = (run / STATE).read_bytes()
    (run / STATE).write_bytes(data[: len(data) // 3])
    err = one_line_error(capsys, train(run, 4 * EP, "--resume"))
    assert f"{run / STATE}: not a readable checkpoint" in err


def test_an_old_format_run_resumes_and_moves_to_the_new_layout(tmp_path, finished_run):
    run = _legacy(copy_run(finished_run, tmp_path / "run"))
    assert train(run, 3 * EP, "--resume") == 0
    assert (run / STATE).is_symlink() and load_checkpoint(run)["counters"]["env_steps"] == 3 * EP
    assert [r["step"] for r in read_jsonl(run / "train.jsonl")] == [EP, 2 * EP, 3 * EP]


def test_resume_with_no_other_flag_continues_from_the_runs_config_yaml(tmp_path, finished_run):
    run = copy_run(finished_run, tmp_path / "run")
    assert main(["train", "--out", str(run), "--resume", "--steps", str(3 * EP)]) == 0
    cfg = load_checkpoint(run)
    assert cfg["counters"]["env_steps"] == 3 * EP
    saved = json.loads(cfg["config"])
    assert saved["train"]["image_size"] == 40 and saved["agent"]["hidden_dim"] == 32  # TINY's, not the defaults


@pytest.mark.parametrize("args, message", [
    (["--set", "hidden_dim=64"], "agent hidden_dim was 32, given 64"),
    (["--set", "encoder.num_filters=16"], "agent encoder.num_filters was 8, given 16"),
    (["--seed", "2"], "train option seed was 1, given 2"),
    (["--agent", "curl", "--crop-size", "32", "--crop-magnitude", "40"], "agent name was"),
])
def test_a_resume_with_a_changed_option_names_it_with_both_values(tmp_path, capsys, finished_run, args, message):
    run = copy_run(finished_run, tmp_path / "run")
    err = one_line_error(capsys, main(["train", "--out", str(run), "--resume", "--quiet", *args]))
    assert message in err and "leave those options out to resume with the run's saved config.yaml" in err


def test_a_fresh_start_in_a_used_directory_without_a_checkpoint_truncates_its_logs(tmp_path, finished_run):
    run = copy_run(finished_run, tmp_path / "run")
    shutil.rmtree(run / CKPT_DIR)  # as if killed before its first checkpoint
    (run / "train.jsonl").write_text((run / "train.jsonl").read_text() * 3)
    assert train(run, EP, "--checkpoint-every", str(EP)) == 0
    assert [r["step"] for r in read_jsonl(run / "train.jsonl")] == [EP]


@pytest.mark.slow
def test_no_buffer_resumes_with_an_empty_buffer_and_new_seed_steps(tmp_path, capsys):
    run = tmp_path / "run"
    assert train(run, 2 * EP, "--no-buffer", "--checkpoint-every", str(EP)) == 0
    assert REPLAY not in verify_checkpoint(latest_checkpoint(run))["files"]
    capsys.readouterr()
    assert train(run, 4 * EP, "--no-buffer", "--resume") == 0
    assert "resuming without a replay buffer" in capsys.readouterr().err
    records = read_jsonl(run / "train.jsonl")
    assert [r["step"] for r in records] == [EP * k for k in range(1, 5)]
    # 26 agent steps before the resume; steps 26..45 refill the buffer (20 seed steps) without updates
    updated = ["train/critic_loss" in r for r in records]
    assert updated == [False, True, False, True]
    assert load_checkpoint(run)["counters"]["learn_from"] == 26 + 20


def test_a_finished_grid_run_drops_its_replay_from_the_checkpoint(tmp_path, finished_run):
    from sslrl_core.checkpoint import drop_file

    run = copy_run(finished_run, tmp_path / "run")
    drop_file(run, REPLAY)
    ckpt = latest_checkpoint(run)
    assert not (ckpt / REPLAY).exists() and not (run / REPLAY).exists()
    assert set(verify_checkpoint(ckpt)["files"]) == {STATE}


# --- a full disk --------------------------------------------------------------------------------------------
def _mount_tmpfs(path: Path, size: str) -> bool:
    path.mkdir()
    if os.geteuid() != 0 or shutil.which("mount") is None:
        return False
    return subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
                          capture_output=True).returncode == 0


@pytest.fixture
def small_disk(tmp_path):
    mount = tmp_path / "disk"
    if not _mount_tmpfs(mount, "6m"):
        pytest.skip("cannot mount a tmpfs here (needs root); test_a_full_disk_mid_write covers the writer")
    yield mount
    subprocess.run(["umount", str(mount)], check=False)


def _fill(disk: Path, leave: int) -> Path:
    ballast = disk / "ballast"
    free = shutil.disk_usage(disk).free
    with open(ballast, "wb") as fh:
        fh.write(bytes(max(0, free - leave)))
    return ballast


@pytest.mark.slow
@pytest.mark.parametrize("leave", ["nothing", "state only"])
def test_a_full_disk_keeps_the_previous_checkpoint(small_disk, capsys, leave):
    run = small_disk / "run"
    assert train(run, EP, "--checkpoint-every", str(EP)) == 0
    before = latest_checkpoint(run)
    sizes = {n: e["size"] for n, e in verify_checkpoint(before)["files"].items()}
    # "state only": the state file fits, the replay buffer hits ENOSPC in the middle of its write
    ballast = _fill(small_disk, 8192 if leave == "nothing" else sizes[STATE] + 64 * 1024)
    capsys.readouterr()
    err = one_line_error(capsys, train(run, 3 * EP, "--resume", "--checkpoint-every", str(EP)))
    assert f"no space left on the device of {run / CKPT_DIR} for a checkpoint: it needs about" in err
    assert "the previous checkpoint is kept" in err
    assert latest_checkpoint(run) == before and verify_checkpoint(before)
    assert sorted(p.name for p in (run / CKPT_DIR).iterdir()) == [LATEST, before.name]  # no temp directory left
    ballast.unlink()
    assert train(run, 3 * EP, "--resume", "--checkpoint-every", str(EP)) == 0  # nothing blocks the next run
    assert [r["step"] for r in read_jsonl(run / "train.jsonl")] == [EP, 2 * EP, 3 * EP]


def test_a_full_disk_mid_write(tmp_path):
    """Without a small disk to fill: a writer that fails with ENOSPC after writing part of its file."""
    import errno

    run = tmp_path / "run"
    write_checkpoint(run, 1, {"a.bin": lambda p: p.write_bytes(b"a" * 100)})
    before = latest_checkpoint(run)

    def full(path: Path) -> None:
        path.write_bytes(b"b" * 50)
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    with pytest.raises(OSError, match="no space left on the device of .* needs about 0.0 MB") as info:
        write_checkpoint(run, 2, {"a.bin": lambda p: p.write_bytes(b"a"), "b.bin": full})
    assert info.value.errno == errno.ENOSPC
    assert latest_checkpoint(run) == before and sorted(os.listdir(run / CKPT_DIR)) == [LATEST, before.name]


# --- kills --------------------------------------------------------------------------------------------------
@pytest.mark.slow
def test_sigkill_at_20_random_moments_resumes_to_the_uninterrupted_result(tmp_path):
    episode = 56  # cartpole for 0.5 s: 7 agent steps
    steps = 8 * episode  # a checkpoint at every episode end, so many kills land inside a write
    argv = [*TINY, "--env-arg", "time_limit=0.5", "--steps", str(steps), "--checkpoint-every", "1",
            "--eval-every", str(4 * episode)]
    proc = subprocess.run([sys.executable, str(Path(__file__).with_name("kill_harness.py")), str(tmp_path),
                           "20", json.dumps(argv)], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    assert report["kills"] == 20 and report["in_write"] >= 5, report
    full, killed = tmp_path / "full", tmp_path / "killed"
    assert read_jsonl(full / "eval.jsonl") == read_jsonl(killed / "eval.jsonl")
    assert [e["step"] for e in read_jsonl(full / "eval.jsonl")] == [4 * episode, 8 * episode]

    def timeless(run):
        return [{k: v for k, v in r.items() if k not in ("duration_s", "fps")} for r in read_jsonl(run / "train.jsonl")]

    assert timeless(full) == timeless(killed) and len(timeless(full)) == 8
    a, b = load_checkpoint(full)["agent"], load_checkpoint(killed)["agent"]
    for part in ("actor", "critic"):
        assert all(torch.equal(a[part][k], b[part][k]) for k in a[part])
    assert (latest_checkpoint(full) / REPLAY).read_bytes() == (latest_checkpoint(killed) / REPLAY).read_bytes()
    assert sorted(os.listdir(killed / CKPT_DIR)) == [LATEST, latest_checkpoint(killed).name]
    assert json.loads((latest_checkpoint(killed) / MANIFEST).read_text())["step"] == steps


# --- stop signals ------------------------------------------------------------------------------------------
def _episodes(out: Path) -> int:
    return len(read_jsonl(out / "train.jsonl")) if (out / "train.jsonl").exists() else 0


def _wait_for_episodes(out: Path, count: int, proc: subprocess.Popen | None = None, timeout: float = 240) -> None:
    import time

    deadline = time.monotonic() + timeout
    while _episodes(out) < count:
        assert time.monotonic() < deadline and (proc is None or proc.poll() is None), f"no episode {count}"
        time.sleep(0.02)


def _timeless(run: Path) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in ("duration_s", "fps")} for r in read_jsonl(run / "train.jsonl")]


@pytest.mark.slow
def test_sigkill_after_a_time_checkpoint_and_sigterm_resume_bit_exact(tmp_path):
    """A time checkpoint (--checkpoint-every-s) is what a kill -9 resumes from; SIGTERM (timeout, systemd,
    Slurm) checkpoints at the episode end, prints the hint and exits 143; the resumed run ends exactly where an
    uninterrupted one does."""
    import signal
    import time

    steps = 4 * EP
    argv = ["--steps", str(steps), "--checkpoint-every", str(100 * EP), "--checkpoint-every-s", "0.01",
            "--eval-every", str(2 * EP)]
    full, out = tmp_path / "full", tmp_path / "run"
    cmd = [sys.executable, "-m", "sslrl", "train", *TINY, *argv, "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 240
        while latest_checkpoint(out) is None:  # the first episode's end, 0.01 s after the start
            assert time.monotonic() < deadline and proc.poll() is None, "no time checkpoint"
            time.sleep(0.01)
        proc.kill()  # SIGKILL: no handler runs; only the time checkpoint of an episode end is there
        proc.communicate(timeout=60)
        saved = load_checkpoint(out)["counters"]["env_steps"]
        assert saved >= EP and saved % EP == 0, saved  # the step count alone would checkpoint at 100 episodes
        done = _episodes(out)
        proc = subprocess.Popen([*cmd, "--resume"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        _wait_for_episodes(out, done + 1, proc)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode == 128 + signal.SIGTERM, err
    assert "sslrl train: stopped by SIGTERM; continue with the same command and --resume" in err
    last = read_jsonl(out / "train.jsonl")[-1]["step"]
    assert last < steps and load_checkpoint(out)["counters"]["env_steps"] == last  # saved at the episode end
    assert f"stopped at env step {last}; it resumes from its checkpoint at env step {last}" in err
    assert train(out, steps, "--resume", *argv[2:]) == 0
    assert train(full, steps, *argv[2:]) == 0
    assert read_jsonl(full / "eval.jsonl") == read_jsonl(out / "eval.jsonl")
    assert _timeless(full) == _timeless(out) and len(_timeless(full)) == 4
    a, b = load_checkpoint(full)["agent"], load_checkpoint(out)["agent"]
    for part in ("actor", "critic"):
        assert all(torch.equal(a[part][k], b[part][k]) for k in a[part])
    assert (latest_checkpoint(full) / REPLAY).read_bytes() == (latest_checkpoint(out) / REPLAY).read_bytes()


@pytest.mark.parametrize("signame", ["SIGINT", "SIGHUP"])
def test_ctrl_c_and_sighup_checkpoint_at_the_episode_end_with_the_resume_hint(tmp_path, capsys, signame):
    """In this process: the signal comes from a thread once the first episode is logged."""
    import signal
    import threading

    signum = getattr(signal, signame)
    before = signal.getsignal(signal.SIGHUP)  # SIG_IGN under nohup (inherited), else SIG_DFL
    out = tmp_path / "run"
    sender = threading.Thread(target=lambda: (_wait_for_episodes(out, 1), os.kill(os.getpid(), signum)))
    sender.start()
    code = train(out, 40 * EP, "--checkpoint-every", str(100 * EP))
    sender.join()
    err = capsys.readouterr().err
    assert code == 128 + signum, err
    name = "Ctrl-C" if signame == "SIGINT" else signame
    assert f"{name}: checkpointing at the end of this episode, then stopping ({name} again to stop now)" in err
    how = "interrupted" if signame == "SIGINT" else "stopped by SIGHUP"
    assert f"sslrl train: {how}; continue with the same command and --resume" in err
    last = read_jsonl(out / "train.jsonl")[-1]["step"]
    assert load_checkpoint(out)["counters"]["env_steps"] == last  # saved at the episode end, out of schedule
    assert f"stopped at env step {last}; it resumes from its checkpoint at env step {last}" in err
    assert signal.getsignal(signal.SIGHUP) == before  # the handlers are given back


def test_a_second_training_of_the_same_directory_is_refused(tmp_path, capsys):
    from sslrl.envs import env_factory
    from sslrl_core.config import TrainConfig
    from sslrl_core.workspace import Workspace
    from tests.core.helpers import tiny_agent_config

    held = tmp_path / "run"
    cfg = TrainConfig(env="dmc:cartpole-swingup", steps=EP, image_size=40, fast_render=True,
                      env_kwargs={"time_limit": 1})
    first = Workspace(cfg, tiny_agent_config(), env_factory(cfg), held, progress=False)
    err = one_line_error(capsys, train(held, EP))
    assert f"{held} is being trained by another process" in err
    first.train()  # the first one is unaffected, and releases the directory when it ends
    assert Workspace(cfg, tiny_agent_config(), env_factory(cfg), held, resume=True, progress=False).env_steps == EP
