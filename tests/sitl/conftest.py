"""Fixtures for the SITL tests: firmware_sim runs as a separate process (``python -m
firmware_sim``) on a free port; the tests talk to it with pymavlink from this process.
Every started process is stopped in the fixture's finalizer."""

from __future__ import annotations

from collections.abc import Callable, Iterator

import pytest

from firmware_sim.client import MavClient, SimProcess, spawn

StartSim = Callable[..., SimProcess]


@pytest.fixture
def start_sim() -> Iterator[StartSim]:
    """Factory: ``start_sim("--speedup", "5", ...)`` starts firmware_sim on a free TCP
    port (unless the arguments name their own endpoint) and stops it after the test."""
    running: list[SimProcess] = []

    def _start(*args: str, endpoint: bool = True) -> SimProcess:
        argv = list(args)
        if endpoint and "--endpoint" not in argv:
            argv += ["--endpoint", "tcpin:127.0.0.1:0"]
        sim = spawn(argv)
        running.append(sim)
        return sim

    yield _start
    for sim in running:
        sim.stop()


@pytest.fixture
def connect() -> Iterator[Callable[..., MavClient]]:
    """Factory: ``connect(sim, sysid=255, signing_key=None)`` opens a MavClient."""
    clients: list[MavClient] = []

    def _connect(sim: SimProcess, **kwargs: object) -> MavClient:
        client = MavClient(sim.tcp_port, **kwargs)  # type: ignore[arg-type]
        clients.append(client)
        return client

    yield _connect
    for client in clients:
        client.close()
