"""Fixtures for the host-side uArm serial client: emulated arms on pseudo-terminals, torn down after each test."""

from __future__ import annotations

from collections.abc import Callable, Iterator

import pytest

from tests.uarm.helpers import DIALECTS, Rig, start_rig


@pytest.fixture(params=DIALECTS)
def dialect(request: pytest.FixtureRequest) -> str:
    return request.param


@pytest.fixture()
def rigs() -> Iterator[Callable[..., Rig]]:
    started: list[Rig] = []

    def start(emulated: str, **kwargs: object) -> Rig:
        rig = start_rig(emulated, **kwargs)
        started.append(rig)
        return rig

    yield start
    for rig in reversed(started):
        rig.shutdown()


@pytest.fixture()
def rig(rigs: Callable[..., Rig], dialect: str) -> Rig:
    return rigs(dialect)
