"""The daemon's link to its autopilot, opened with the configured ids and signing key, and
the built-in firmware_sim started as a child process where no autopilot is named."""

from __future__ import annotations

import contextlib
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path

from rovpilot.app.errors import LaunchError
from rovpilot.daemon.settings import DaemonSettings
from rovpilot.daemon.vehicle_link import VehicleLink
from rovpilot.exceptions import ExitCode


def open_link(url: str, settings: DaemonSettings) -> VehicleLink:
    """The daemon's ``VehicleLink`` to ``url`` with ``settings``' ids and signing key.
    Raises ``LaunchError``: ``USAGE`` for a signing key file that is unreadable, not a key
    or readable by others (the file and why), ``STARTUP`` when the connection cannot be
    opened."""
    from rovpilot.link.signing import SigningKeyError, load_key_file

    try:
        key = load_key_file(Path(settings.signing_key_file).expanduser()) \
            if settings.signing_key_file else None
    except SigningKeyError as exc:
        raise LaunchError(ExitCode.USAGE, str(exc)) from exc
    try:
        return VehicleLink(url, time.monotonic, system_id=settings.system_id,
                           component_id=settings.component_id, signing_key=key,
                           signing_state_file=settings.signing_state_path,
                           announce_as_vehicle=settings.announce_as_vehicle)
    except (ConnectionError, OSError, ValueError) as exc:
        raise LaunchError(ExitCode.STARTUP, str(exc)) from exc


def start_builtin(world: str, world_dir: Path, *, vehicle: str, seed: int, lockstep: bool,
                  speedup: float, truth_dir: Path | None, stack: contextlib.ExitStack,
                  say: Callable[[str], None]) -> str:
    """Start firmware_sim as a child (stopped when ``stack`` closes) in ``world`` (TOML
    text, written to ``world_dir``); its URL. Raises ``LaunchError`` (``STARTUP``) when it
    does not start."""
    from firmware_sim.client import start_in_world

    try:
        child = start_in_world(world, world_dir, vehicle=vehicle, seed=seed,
                               lockstep=lockstep, speedup=speedup, truth_dir=truth_dir)
    except (RuntimeError, TimeoutError) as exc:
        raise LaunchError(ExitCode.STARTUP,
                          f"the built-in firmware_sim did not start: {exc}") from exc
    stack.callback(child.stop)
    say(f"firmware_sim started (pid {child.process.pid}, " + (
        "lockstep" if lockstep else f"real time x{speedup:g}") + ")")
    return f"tcp:127.0.0.1:{child.tcp_port}"


@contextlib.contextmanager
def scratch_dir() -> Iterator[Path]:
    """A temporary folder for the built-in firmware_sim's world when there is no log."""
    with tempfile.TemporaryDirectory(prefix="rovpilot-run-") as d:
        yield Path(d)
