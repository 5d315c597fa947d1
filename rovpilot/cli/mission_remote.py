"""``rovpilot mission upload|list|remove|start|pause|resume|abort|status --connect URL``:
the mission library and the mission of a daemon running ``rovpilot run --idle``, over
MAVLink (FTP for files, COMMAND_LONG for the rest). Each prints what the vehicle answered
and exits 0 when it agreed, 1 when it refused, 3 when it did not answer, 2 for bad
arguments."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from rovpilot.cli.common import number
from rovpilot.exceptions import ExitCode


def register(sub: Any) -> None:
    """Add the remote sub-commands to ``rovpilot mission``."""
    mav_id = number(int, min_value=1, max_value=255)

    def add(name: str, help_: str) -> argparse.ArgumentParser:
        p = sub.add_parser(name, help=help_)
        p.add_argument("--connect", required=True, metavar="URL",
                       help="where the vehicle's MAVLink is: udpin:0.0.0.0:14550, "
                            "udpout:HOST:PORT, tcp:HOST:PORT, /dev/DEVICE,BAUD")
        p.add_argument("--system-id", type=mav_id, default=254,
                       help="our system id (default 254: not QGroundControl's 255)")
        p.add_argument("--target-system", type=mav_id, default=None,
                       help="the daemon's system id (default: the first one heard)")
        p.add_argument("--target-component", type=mav_id, default=191,
                       help="the daemon's component id (default 191)")
        p.add_argument("--signing-key", metavar="FILE",
                       help="MAVLink 2 signing key file (as the daemon's signing_key_file): "
                            "sign our messages, drop unsigned ones")
        p.add_argument("--timeout", type=number(float, min_value=0.5, max_value=600.0),
                       default=10.0,
                       help="s to wait for the vehicle (default 10)")
        p.set_defaults(func=run)
        return p

    upload = add("upload", "put a mission file into the vehicle's library (validated there)")
    upload.add_argument("file", metavar="FILE")
    upload.add_argument("--as", dest="name", metavar="NAME",
                        help="name in the library (default: the file's)")
    add("list", "the vehicle's mission library")
    remove = add("remove", "delete a mission from the vehicle's library")
    remove.add_argument("name", metavar="NAME")
    start = add("start", "start a library mission (MAV_CMD_MISSION_START)")
    start.add_argument("name", metavar="NAME")
    start.add_argument("--wait", type=number(float, min_value=1.0, max_value=1e7),
                       metavar="S", default=None,
                       help="follow the mission until the daemon is idle again (at most S "
                            "seconds); exit 1 when it did not complete")
    add("pause", "pause the mission flying (MAV_CMD_DO_PAUSE_CONTINUE 0)")
    add("resume", "resume a paused mission (MAV_CMD_DO_PAUSE_CONTINUE 1)")
    add("abort", "stop the mission: neutral thrusters, back to idle "
                 "(MAV_CMD_DO_FLIGHTTERMINATION)")
    status = add("status", "what the daemon is doing (its HEARTBEAT)")
    status.add_argument("--wait", type=number(float, min_value=1.0, max_value=1e7),
                        metavar="S", default=None,
                        help="wait (at most S seconds) until the daemon is idle; exit 1 when "
                             "its last mission did not complete")


def run(args: argparse.Namespace) -> int:
    """Do one remote operation; print the answer."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    from rovpilot.daemon import remote

    action = args.mission_command
    if action == "upload" and not Path(args.file).is_file():
        print(f"rovpilot mission upload: {args.file}: no such file", file=sys.stderr)
        return ExitCode.USAGE
    from rovpilot.link.signing import SigningKeyError, load_key_file

    try:
        key = load_key_file(args.signing_key) if args.signing_key else None
    except SigningKeyError as exc:
        print(f"rovpilot mission {action}: {exc}", file=sys.stderr)
        return ExitCode.USAGE
    try:
        client = remote.RemoteDaemon(args.connect, system_id=args.system_id,
                                     target_system=args.target_system,
                                     target_component=args.target_component,
                                     timeout=args.timeout, signing_key=key)
    except (OSError, ValueError) as exc:
        print(f"rovpilot mission {action}: {args.connect}: {exc}", file=sys.stderr)
        return ExitCode.USAGE
    with client:
        if action == "upload":
            answer = client.upload(Path(args.file), args.name)
        elif action == "list":
            answer = client.list()
        elif action == "remove":
            answer = client.remove(args.name)
        elif action == "start":
            answer = client.start(args.name)
            if answer.ok and args.wait is not None:
                followed = client.wait_idle(args.wait)
                answer = remote.RemoteAnswer(followed.ok, answer.lines + followed.lines,
                                             followed.timed_out)
        elif action == "pause":
            answer = client.command(mavlink.MAV_CMD_DO_PAUSE_CONTINUE, 0, what="pause")
        elif action == "resume":
            answer = client.command(mavlink.MAV_CMD_DO_PAUSE_CONTINUE, 1, what="resume")
        elif action == "abort":
            answer = client.command(mavlink.MAV_CMD_DO_FLIGHTTERMINATION, 1, what="abort")
        else:
            answer = client.status()
            if answer.ok and args.wait is not None:
                followed = client.wait_idle(args.wait, started=False)
                answer = remote.RemoteAnswer(followed.ok, answer.lines + followed.lines
                                             + client.status().lines, followed.timed_out)
        hint = None if answer.ok else client.signing_hint()
    for line in answer.lines:
        print(line)
    if hint is not None:
        print(hint)
    if answer.ok:
        return ExitCode.OK
    return ExitCode.NO_ANSWER if answer.timed_out else ExitCode.FAILED
