"""The launcher's ``--view`` and ``--dry-run``: the stack's node list, changed before it starts."""

from __future__ import annotations

import os
import secrets

from ros_nodes.launcher import NodeSpec

TOKEN_ENV = "SSLRL_VIEW_TOKEN"  # sslrl.view.node's (not imported here: it loads rclpy and foxglove)

VIEW_MODULE = "sslrl.view.node"


def view_spec(port: int = 8765, host: str = "127.0.0.1", max_step_m: float | None = None) -> NodeSpec:
    parameters = {"port": int(port), "host": host}
    if max_step_m is not None:
        parameters["max_step_m"] = float(max_step_m)
    return NodeSpec("view", VIEW_MODULE, parameters=parameters, critical=False)  # it only watches


def adapt_stack(specs: list[NodeSpec], dry_run: bool = False, view_port: int | None = None) -> list[NodeSpec]:
    if dry_run:
        from sslrl.bringup.dry_run import dry_run_specs

        specs = dry_run_specs(specs)
    if view_port is not None:
        if not 0 <= view_port <= 65535:
            raise ValueError(f"--view-port must be 0..65535, got {view_port}")
        learner = next((s for s in specs if s.name == "learner"), None)
        step = learner.parameters.get("max_step_m") if learner is not None else None
        # One control token for the stack's life (the view inherits the environment): a restarted view keeps
        # the URL the operator has open.
        os.environ.setdefault(TOKEN_ENV, secrets.token_urlsafe(18))
        specs = [*specs, view_spec(view_port, max_step_m=step)]
    return specs
