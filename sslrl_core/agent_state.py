"""What an agent's checkpoint holds, declared once per agent class instead of a state_dict block per agent.

An agent lists the attributes that have their own ``state_dict`` (networks and optimisers; an attribute that is
None, such as an optimiser a preset does not use, is skipped) and its ``torch.Generator``s; ``num_updates`` is
always saved. Anything else (SAC's log-temperature tensor) goes through ``_extra_state`` / ``_load_extra_state``.
The keys are the attribute names, so the checkpoints of earlier versions load unchanged.
"""

from __future__ import annotations

from typing import Any, ClassVar


class CheckpointedAgent:
    """Mixin: ``state_dict`` and ``load_state_dict`` from ``STATE_PARTS`` and ``STATE_GENERATORS``."""

    STATE_PARTS: ClassVar[tuple[str, ...]] = ()
    """Attributes with ``state_dict`` / ``load_state_dict`` (modules, optimisers); None-valued ones skipped."""
    STATE_GENERATORS: ClassVar[tuple[str, ...]] = ()
    """``torch.Generator`` attributes, saved with ``get_state``."""
    num_updates: int

    def _extra_state(self) -> dict[str, Any]:
        return {}

    def _load_extra_state(self, state: dict[str, Any]) -> None:
        return None

    def state_dict(self) -> dict[str, Any]:
        state: dict[str, Any] = {name: part.state_dict() for name in self.STATE_PARTS
                                 if (part := getattr(self, name)) is not None}
        state["num_updates"] = self.num_updates
        state.update({name: getattr(self, name).get_state() for name in self.STATE_GENERATORS})
        state.update(self._extra_state())
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        for name in self.STATE_PARTS:
            part = getattr(self, name)
            if part is not None:
                part.load_state_dict(state[name])
        self.num_updates = int(state["num_updates"])
        for name in self.STATE_GENERATORS:
            getattr(self, name).set_state(state[name])
        self._load_extra_state(state)
