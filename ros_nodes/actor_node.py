"""The actor of ``--split remote-local``, on the robot host: the reacher over topics (``RosReacherEnv``, on the
robot host's own clock), acted on from a copy of the policy that the learner host sends back
(``sslrl_core.remote.actor``); every transition streams to the learner host on ``/split/items``.

Its parameters are the learner's (``ros_nodes.learner_node``: the same names, so ``--set learner.X=...`` reaches
both hosts) plus ``sslrl_core.remote.options.SplitOptions``; it reads the env's settings (episode_steps,
step_period_s, ...), seed, image_size, fault_retries and fault_backoff_s, and the split's outbox_steps and
resend_s. The agent's configuration comes from the learner host with its first policy message. It publishes
/learner/status (the robot side's state, with the policy version it acts with and the items unacknowledged).
"""

from __future__ import annotations

import signal
import sys

if __name__ == "__main__":  # stopped while importing torch: nothing to save, no traceback
    for _signum in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(_signum, lambda signum, frame: sys.exit(128 + signum))

import torch

from ros_nodes.learner_node import read_parameters, run_configs, torch_node_main
from ros_nodes.ros_env import RosReacherEnv, close_node, open_node
from ros_nodes.split_link import RosActorLink
from sslrl_core.remote.actor import RemoteActor
from sslrl_core.remote.options import SplitOptions


def run(args: list[str] | None = None) -> dict:
    context, node = open_node("actor", args)
    env = None
    try:
        options, given, env_cfg, split = read_parameters(node, SplitOptions)
        train_cfg, _ = run_configs(node, options, given)
        torch.set_num_threads(train_cfg.num_threads or 1)  # acting is one small forward pass per step
        env = RosReacherEnv(env_cfg, node=node, image_size=train_cfg.image_size)
        link = RosActorLink(node)
        actor = RemoteActor(env, link, seed=train_cfg.seed, outbox_steps=split.outbox_steps, resend_s=split.resend_s,
                            fault_retries=train_cfg.fault_retries, fault_backoff_s=train_cfg.fault_backoff_s)
        actor.status_hooks.append(env.status.hook)
        # The link to the learner host carries the /split messages only: the frames and moves stay on this host.
        env.status.add_values(lambda: {**link.meter.rates(), "split": "remote-local", "env_step": actor.env_step,
                                       "policy_version": actor.policy_version, "unacknowledged": len(actor.outbox)})
        result = actor.run()
        result["env_stats"] = env.summary()
        result["link"] = {"bytes_out": link.bytes_out, "bytes_in": link.bytes_in, "corrupt": link.corrupt}
        return result
    finally:
        close_node(context, node, env)


def main(args: list[str] | None = None) -> None:
    from sslrl_core.errors import FaultLimitError

    torch_node_main(run, args, (ValueError, TimeoutError, FaultLimitError))


if __name__ == "__main__":
    main()
