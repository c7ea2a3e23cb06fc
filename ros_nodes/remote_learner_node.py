"""The learner of ``--split remote-local``, on the learner host: updates from the robot host's items
(``/split/items``) and sends the policy back (``/split/policy``), ``sslrl_core.remote.learner``. The run
directory (``out``: config, logs, checkpoints with the replay buffer) lives here and is resumed when it holds a
checkpoint of this mode.

Its parameters are the learner's (``ros_nodes.learner_node``) plus ``sslrl_core.remote.options.SplitOptions``; it
reads the run's settings (agent, out, batch_size, hidden_dim, crops, steps, seed, seed_steps, replay_capacity,
image_size, eval_every, eval_episodes, checkpoint_every, device, num_threads, max_updates_per_step) and the split's
policy_period_s and policy_dtype. It needs no clock probe: every stamp is compared on the robot host.
"""

from __future__ import annotations

import signal
import sys
import threading
from pathlib import Path

if __name__ == "__main__":  # stopped while importing torch: nothing to save, no traceback
    for _signum in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(_signum, lambda signum, frame: sys.exit(128 + signum))

import gymnasium as gym
import numpy as np
from rclpy.executors import SingleThreadedExecutor

from ros_nodes import contract
from ros_nodes.learner_node import read_parameters, run_configs, torch_node_main
from ros_nodes.ros_env import open_node
from ros_nodes.split_link import RosLearnerLink
from sslrl_core.remote.learner import RemoteLearner
from sslrl_core.remote.options import SplitOptions
from sslrl_core.workspace import CHECKPOINT


def reacher_spaces(image_size: int) -> tuple[gym.spaces.Box, gym.spaces.Box]:
    """The robot's observation (one frame per camera, channels first) and action spaces, as RosReacherEnv's."""
    obs = gym.spaces.Box(0, 255, (3 * len(contract.CAMERAS), image_size, image_size), np.uint8)
    return obs, gym.spaces.Box(-1.0, 1.0, (3,), np.float32)


def run(args: list[str] | None = None) -> dict:
    context, node = open_node("learner", args)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, name="remote-learner-executor", daemon=True)
    try:
        options, given, _env_cfg, split = read_parameters(node, SplitOptions)
        train_cfg, agent_cfg = run_configs(node, options, given)
        link = RosLearnerLink(node)
        spinner.start()
        out = Path(options.out)
        resume = (out / CHECKPOINT).exists()
        obs_space, action_space = reacher_spaces(train_cfg.image_size)
        learner = RemoteLearner(train_cfg, agent_cfg, link, out, obs_space=obs_space, action_space=action_space,
                                resume=resume, max_updates_per_step=options.max_updates_per_step,
                                policy_period_s=split.policy_period_s, policy_dtype=split.policy_dtype)
        print(f"learner: remote-local, {agent_cfg.name} at {train_cfg.image_size} px; waiting for the robot host's "
              f"actor on {contract.SPLIT_ITEMS.name}", flush=True)
        result = learner.train()
        result["link"] = {"bytes_in": link.bytes_in, "bytes_out": link.bytes_out}
        return result
    finally:
        executor.shutdown()
        if spinner.is_alive():
            spinner.join(timeout=5.0)
        if context.ok():
            node.destroy_node()
            context.try_shutdown()


def main(args: list[str] | None = None) -> None:
    from sslrl_core.errors import CheckpointError

    torch_node_main(run, args, (ValueError, FileExistsError, FileNotFoundError, CheckpointError))


if __name__ == "__main__":
    main()
