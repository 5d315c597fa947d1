"""The service (``rovpilot run --idle``) put together: its configuration checked, the
built-in firmware_sim started where no autopilot is named, the link, the notifier, the
``Service`` and, when a port is configured, the web page."""

from __future__ import annotations

import contextlib
from collections.abc import Callable

from rovpilot.app.connect import open_link, scratch_dir, start_builtin
from rovpilot.app.errors import LaunchError
from rovpilot.daemon.service import Service
from rovpilot.daemon.settings import Config
from rovpilot.exceptions import ExitCode


def start_service(config: Config, stack: contextlib.ExitStack, *, seed: int, speedup: float,
                  say: Callable[[str], None]) -> Service:
    """The service, ready to ``run()``; everything it opened closes with ``stack``. A
    vehicle or gain file that does not load is refused now, not at the first start.
    Raises ``LaunchError``."""
    from rovpilot.control.gains import load_preset_tables
    from rovpilot.daemon.builtin import world_text
    from rovpilot.daemon.notify import Notifier
    from rovpilot.defaults import DEFAULT_VEHICLE
    from rovpilot.exceptions import RovpilotError
    from rovpilot.vehicle import load_vehicle
    from rovpilot.world import cabin

    try:
        if config.service.vehicle:
            load_vehicle(config.service.vehicle)
        if config.service.gains:
            load_preset_tables(config.service.gains)
    except (RovpilotError, ValueError, OSError) as exc:
        raise LaunchError(ExitCode.USAGE, str(exc)) from exc
    url = config.service.connect
    if not url:
        tank = cabin()
        url = start_builtin(world_text(tank, (tank.length / 2, tank.width / 2, 2.0), 0.0),
                            stack.enter_context(scratch_dir()),
                            vehicle=config.service.vehicle or DEFAULT_VEHICLE, seed=seed,
                            lockstep=False, speedup=speedup, truth_dir=None, stack=stack,
                            say=say)
    link = open_link(url, config.daemon)
    stack.callback(link.close)
    notifier = Notifier()
    stack.callback(notifier.close)
    tap = None
    if config.service.web_port >= 0:
        from rovpilot.web import LiveTap

        tap = LiveTap()
    try:
        service = Service(config.daemon, config.service, link, say=say, notifier=notifier,
                          live=tap)
    except OSError as exc:
        raise LaunchError(ExitCode.USAGE, str(exc)) from exc
    if tap is not None:
        from rovpilot.web import WebServer
        from rovpilot.web.server import WebError

        try:
            web = WebServer(service, config.service.web_port, config.service.web_host, tap=tap)
        except WebError as exc:
            raise LaunchError(ExitCode.USAGE, str(exc)) from exc
        stack.callback(web.close)
        say(f"web page: {web.url}")
    return service
