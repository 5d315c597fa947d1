"""The systemd unit that runs the daemon as a service (``rovpilot config systemd``).

Type=notify: the service says READY once its link is open, STATUS at every transition and
pings the watchdog with its own HEARTBEAT (once a second; ``WatchdogSec`` is 10 s), so a
hung loop is restarted. Output goes to journald. Runs as an unprivileged user in the
``dialout`` group (serial autopilots), state under ``/var/lib/rovpilot`` (missions, logs),
configuration in ``/etc/rovpilot/rovpilot.toml``.
"""

from __future__ import annotations

UNIT = """\
# rovpilot: the companion daemon as a service - docs/daemon.md, "Running as a service".
# Install: rovpilot config systemd > /etc/systemd/system/rovpilot.service
#          systemctl daemon-reload && systemctl enable --now rovpilot
[Unit]
Description=rovpilot companion daemon (MDSMAC trajectory tracking over MAVLink)
After=network-online.target
Wants=network-online.target
StartLimitIntervalSec=60
StartLimitBurst=10

[Service]
Type=notify
NotifyAccess=main
ExecStart={exec_start} run --idle --no-progress --config {config}
Restart=always
RestartSec=2
WatchdogSec=10
TimeoutStartSec=60
TimeoutStopSec=20
KillSignal=SIGTERM
User={user}
Group={user}
SupplementaryGroups=dialout
StateDirectory=rovpilot
ConfigurationDirectory=rovpilot
WorkingDirectory=/var/lib/rovpilot
Environment=PYTHONUNBUFFERED=1
Environment=NUMBA_CACHE_DIR=/var/lib/rovpilot/numba
StandardOutput=journal
StandardError=journal
SyslogIdentifier=rovpilot
Nice=-5
NoNewPrivileges=yes
ProtectSystem=strict
ProtectHome=read-only
PrivateTmp=yes
ReadWritePaths=/var/lib/rovpilot

[Install]
WantedBy=multi-user.target
"""


def unit_text(exec_start: str, user: str = "rovpilot",
              config: str = "/etc/rovpilot/rovpilot.toml") -> str:
    """The unit file with ``exec_start`` (the ``rovpilot`` program), ``user`` and the
    configuration file's path."""
    for name, value in (("exec_start", exec_start), ("user", user), ("config", config)):
        if not value or any(c in value for c in "\n\r\"'\\") or (name != "exec_start"
                                                                  and " " in value):
            raise ValueError(f"{name}: {value!r} cannot go into a unit file")
    return UNIT.format(exec_start=exec_start, user=user, config=config)
