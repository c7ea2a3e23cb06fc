"""The accelerator data path on CPU: device/pinned replays, the prefetcher, metrics read once.

Without CUDA these classes run their CPU branches (no pinning, no streams), which must give exactly the
batches, updates and resumes of the plain path; the CUDA branches differ only in where memory lives.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from sslrl_core.accelerator import compile_modules, configure_device
from sslrl_core.device_replay import (
    DeviceFrameReplay,
    PinnedFrameReplay,
    copy_contents,
    frame_ring_bytes,
    make_frame_replay,
    to_device_replay,
)
from sslrl_core.metrics import MetricMeans, to_floats
from sslrl_core.prefetch import PrefetchSampler
from sslrl_core.replay import FrameReplayBuffer
from sslrl_core.sac import SACAgent
from tests.core.helpers import tiny_agent_config
from tests.core.test_replay import _fill

GEOMETRY = ((9, 8, 8), 3, (2,))
CROP_40 = {"out_size": 32, "magnitude": 40}


def _curl():
    return tiny_agent_config("curl", rl_aug=CROP_40, ssl_aug=CROP_40)


def _filled(cls, rng, lengths=(6,) * 8, **kw):
    buf = cls(20, *GEOMETRY, frame_capacity=24, **kw)  # small rings: the test wraps both
    _fill(buf, rng, list(lengths))
    return buf


@pytest.mark.parametrize("cls", [DeviceFrameReplay, PinnedFrameReplay])
def test_device_and_pinned_replays_give_the_host_buffers_batches(cls):
    host = _filled(FrameReplayBuffer, np.random.default_rng(0))
    other = _filled(cls, np.random.default_rng(0), device="cpu")
    idx = np.random.default_rng(1).integers(host.transitions_written - len(host), host.transitions_written, 64)
    want, got = host.gather(idx), other.gather(idx)
    for a, b in zip(want, got, strict=True):
        assert isinstance(b, torch.Tensor)
        assert np.array_equal(a, b.numpy()) and b.numpy().dtype == a.dtype and b.shape == a.shape
    # The staging buffers are reused: a later gather must not change a batch already handed out.
    first = [t.clone() for t in got]
    other.gather(idx[::-1].copy())
    other.gather(idx[:7])
    assert all(torch.equal(a, b) for a, b in zip(first, got, strict=True))
    assert other.staging.bytes_uploaded > 0


def test_device_replay_saves_loads_and_converts(tmp_path):
    dev = _filled(DeviceFrameReplay, np.random.default_rng(2), device="cpu")
    dev.add_reset(np.random.default_rng(3).integers(0, 256, (9, 8, 8), dtype=np.uint8))  # an open episode
    dev.save(tmp_path / "r.npz")
    host = FrameReplayBuffer.load(tmp_path / "r.npz")
    back = DeviceFrameReplay(host.capacity, host.obs_shape, host.frame_stack, host.action_shape,
                             host.frame_capacity, device="cpu")
    copy_contents(host, back)
    idx = np.arange(host.transitions_written - len(host), host.transitions_written)
    for a, b, c in zip(host.gather(idx), dev.gather(idx), back.gather(idx), strict=True):
        assert np.array_equal(a, b.numpy()) and np.array_equal(a, c.numpy())
    assert back.frames.episode_start == dev.frames.episode_start and len(back) == len(dev)
    assert to_device_replay(host, "cpu") is host and isinstance(make_frame_replay(10, *GEOMETRY, "cpu"),
                                                                 FrameReplayBuffer)
    assert frame_ring_bytes(100_000, (9, 100, 100), 3) == FrameReplayBuffer.default_frame_capacity(100_000, 3) * 30000


def test_an_update_from_device_tensors_equals_the_numpy_update():
    cfg = _curl()
    params = []
    for cls in (FrameReplayBuffer, DeviceFrameReplay):
        kw = {"device": "cpu"} if cls is DeviceFrameReplay else {}
        buf = cls(200, (9, 40, 40), 3, (2,), **kw)
        _fill(buf, np.random.default_rng(4), [30, 30])
        torch.manual_seed(0)  # the networks' initialisation draws from torch's global generator
        agent = SACAgent(cfg, (9, 40, 40), 2, seed=0, prefetch=False)
        rng = np.random.default_rng(5)
        metrics = [to_floats(agent.train_step(buf, rng)) for _ in range(3)]
        params.append((metrics, [p.detach().clone() for p in agent.critic.parameters()]))
    (m_host, p_host), (m_dev, p_dev) = params
    assert m_host == m_dev
    assert all(torch.equal(a, b) for a, b in zip(p_host, p_dev, strict=True))


def test_train_step_returns_tensors_and_update_floats():
    cfg = _curl()
    buf = FrameReplayBuffer(100, (9, 40, 40), 3, (2,))
    _fill(buf, np.random.default_rng(6), [20])
    agent = SACAgent(cfg, (9, 40, 40), 2, seed=0)
    lazy = agent.train_step(buf, np.random.default_rng(7))
    assert lazy and all(isinstance(v, torch.Tensor) and v.dim() == 0 and not v.requires_grad for v in lazy.values())
    assert any(k.startswith("train/ssl/") for k in lazy)
    eager = agent.update(buf.sample(8, np.random.default_rng(8)))
    # (update 1 skips the actor: actor_update_freq 2)
    assert "train/critic_loss" in eager and set(eager) <= set(lazy) and all(type(v) is float for v in eager.values())


def test_metric_means_equal_numpy_means_of_the_floats():
    rng = np.random.default_rng(9)
    values = [{"a": torch.tensor(float(rng.normal()), dtype=torch.float32), "b": float(rng.normal()),
               "c": torch.tensor(rng.normal(), dtype=torch.float64)} for _ in range(7)]
    means = MetricMeans()
    for v in values:
        means.add(v)
    got = means.means()
    for key in ("a", "b", "c"):
        assert got[key] == float(np.mean([float(v[key]) for v in values]))
    assert len(means) == 0 and means.means() == {}
    assert to_floats({"x": torch.tensor(1.5), "y": 2}) == {"x": 1.5, "y": 2.0}


def _add_random_step(buf, data_rng):
    if buf.frames.episode_start is None:  # the filled episodes are closed: open one for the steps to come
        buf.add_reset(data_rng.integers(0, 256, buf.obs_shape, dtype=np.uint8))
    buf.add(data_rng.uniform(-1, 1, 2).astype(np.float32), float(data_rng.normal()),
            data_rng.integers(0, 256, buf.obs_shape, dtype=np.uint8), False, False)


def test_prefetcher_draws_the_next_batch_right_after_this_one_and_cancel_rewinds():
    buf = _filled(FrameReplayBuffer, np.random.default_rng(10))
    rng, ref_rng, data_rng = (np.random.default_rng(11) for _ in range(3))
    sampler = PrefetchSampler(buf, 16, rng)
    try:
        first = sampler.next()  # sampled now; the second batch's indices are drawn next, before the add
        ref_first = buf.gather(buf.sample_indices(16, ref_rng))
        ref_idx2 = buf.sample_indices(16, ref_rng)
        ref_second = buf.gather(ref_idx2)  # before the add below: what the prefetcher must have gathered
        _add_random_step(buf, data_rng)
        second = sampler.next()
        for a, b, c, d in zip(first, ref_first, second, ref_second, strict=True):
            assert np.array_equal(a, b) and np.array_equal(c, d)
        _add_random_step(buf, data_rng)
        sampler.cancel()  # drops the third batch: rng is back where it was after the second draw
        assert rng.bit_generator.state == ref_rng.bit_generator.state
        third = sampler.next()  # sampled now, from the replay with both adds
        ref_third = buf.sample(16, ref_rng)
        assert all(np.array_equal(a, b) for a, b in zip(third, ref_third, strict=True))
        rng.random()  # the rng moved under a pending batch: cancelling must refuse, not silently rewind
        with pytest.raises(RuntimeError, match="rng was used"):
            sampler.cancel()
    finally:
        sampler._pending = None
        sampler.close()
    assert buf.before_write is None


def _run(agent, buf, rng, data_rng, steps):
    for _ in range(steps):
        agent.train_step(buf, rng)
        _add_random_step(buf, data_rng)


def test_prefetching_agent_is_deterministic_and_resumes_exactly(tmp_path):
    cfg = tiny_agent_config("sac-aug-100", batch_size=8, rl_aug={"out_size": 16, "magnitude": 20})

    def fresh():
        buf = FrameReplayBuffer(60, (9, 20, 20), 3, (2,))
        _fill(buf, np.random.default_rng(12), [10, 10])
        torch.manual_seed(0)
        return buf, SACAgent(cfg, (9, 20, 20), 2, seed=0, prefetch=True)

    def finish(agent):
        agent.close()
        return [p.detach().clone() for p in agent.critic.parameters()]

    buf, agent = fresh()
    torch.manual_seed(1)
    rng, data_rng = np.random.default_rng(13), np.random.default_rng(14)
    _run(agent, buf, rng, data_rng, 3)
    torch.save(agent.state_dict(), tmp_path / "agent.pt")  # cancels the pending batch, as a checkpoint does
    saved = (rng.bit_generator.state, data_rng.bit_generator.state)
    torch_rng = torch.get_rng_state()  # the policy's sampling noise (the workspace saves it too)
    buf.save(tmp_path / "replay.npz")
    _run(agent, buf, rng, data_rng, 4)
    uninterrupted = finish(agent)

    _, resumed = fresh()
    resumed.load_state_dict(torch.load(tmp_path / "agent.pt", weights_only=False))
    buf2 = FrameReplayBuffer.load(tmp_path / "replay.npz")
    rng2, data_rng2 = np.random.default_rng(), np.random.default_rng()
    rng2.bit_generator.state, data_rng2.bit_generator.state = saved
    torch.set_rng_state(torch_rng)
    _run(resumed, buf2, rng2, data_rng2, 4)
    assert all(torch.equal(a, b) for a, b in zip(uninterrupted, finish(resumed), strict=True))

    buf3, again = fresh()  # and a second uninterrupted run is the same run
    torch.manual_seed(1)
    rng3, data_rng3 = np.random.default_rng(13), np.random.default_rng(14)
    _run(again, buf3, rng3, data_rng3, 3)
    again.state_dict()
    _run(again, buf3, rng3, data_rng3, 4)
    assert all(torch.equal(a, b) for a, b in zip(uninterrupted, finish(again), strict=True))


def test_cpu_agents_do_not_prefetch_unless_asked():
    agent = SACAgent(tiny_agent_config("sac-aug-100"), (9, 40, 40), 2)
    buf = agent.make_replay(50)
    assert type(buf) is FrameReplayBuffer and not agent._use_prefetch(buf)


def test_cpu_settings_stay_untouched_and_compile_modes_are_checked():
    before = (torch.backends.cuda.matmul.allow_tf32, torch.backends.cudnn.allow_tf32, torch.backends.cudnn.benchmark)
    configure_device(torch.device("cpu"))
    assert (torch.backends.cuda.matmul.allow_tf32, torch.backends.cudnn.allow_tf32,
            torch.backends.cudnn.benchmark) == before
    module = torch.nn.Linear(2, 2)
    compile_modules([module], None)  # off: the module stays eager
    assert module._compiled_call_impl is None
    with pytest.raises(ValueError, match="unknown torch.compile mode 'fast'"):
        compile_modules([module], "fast")
