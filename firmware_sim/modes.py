"""ArduSub's flight modes (custom_mode numbers in HEARTBEAT and MAV_CMD_DO_SET_MODE)."""

from __future__ import annotations

MODES: dict[str, int] = {
    "STABILIZE": 0,
    "ACRO": 1,
    "ALT_HOLD": 2,
    "AUTO": 3,
    "GUIDED": 4,
    "CIRCLE": 7,
    "SURFACE": 9,
    "POSHOLD": 16,
    "MANUAL": 19,
}
MODE_NAMES: dict[int, str] = {number: name for name, number in MODES.items()}

#: Modes that need a position estimate (ArduSub refuses them without one, e.g. no DVL).
POSITION_MODES: frozenset[int] = frozenset({MODES["AUTO"], MODES["GUIDED"], MODES["CIRCLE"],
                                            MODES["POSHOLD"]})

BOOT_MODE = MODES["MANUAL"]
