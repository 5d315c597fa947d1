"""What the autopilot says about itself, watched while the daemon drives the thrusters:
armed or not (HEARTBEAT base_mode MAV_MODE_FLAG_SAFETY_ARMED), its flight mode
(custom_mode), its system_status, its failsafe texts ("Leak Detected", "Battery 1 is
low ..."), and its outputs cut (SERVO_OUTPUT_RAW 0 us on every thruster). Disarming
(seen in either), a mode change the daemon did not ask for (ArduSub switches to SURFACE
on a leak, a low battery or a lost GCS), CRITICAL or EMERGENCY, or a failsafe text is the
autopilot taking the vehicle back: ``AutopilotState`` turns each into an
``AutopilotStop`` the daemon ends the flight with (neutral thrusters at once). Takes
messages and times as arguments: no clocks, no I/O."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

ARMED_FLAG = mavlink.MAV_MODE_FLAG_SAFETY_ARMED  # 128
ARDUSUB_MODE_SURFACE = mavlink.SUB_MODE_SURFACE
#: ArduSub's custom_mode names (the ones a failsafe or an operator switches to).
ARDUSUB_MODES = {0: "STABILIZE", 1: "ACRO", 2: "ALT_HOLD", 3: "AUTO", 4: "GUIDED",
                 7: "CIRCLE", 9: "SURFACE", 16: "POSHOLD", 19: "MANUAL", 20: "MOTOR_DETECT",
                 21: "SURFTRAK"}
#: system_status values that mean a failsafe is active.
FAILSAFE_STATES = {mavlink.MAV_STATE_CRITICAL: "CRITICAL",
                   mavlink.MAV_STATE_EMERGENCY: "EMERGENCY"}
#: Beginnings of the STATUSTEXTs ArduSub sends when a failsafe triggers.
FAILSAFE_TEXTS = ("Leak Detected", "Battery")


def mode_name(custom_mode: int) -> str:
    """ArduSub's name of ``custom_mode`` (or the number)."""
    return ARDUSUB_MODES.get(int(custom_mode), str(int(custom_mode)))


def is_armed(heartbeat: Any) -> bool:
    """Whether a HEARTBEAT says the motors are armed."""
    return bool(int(heartbeat.base_mode) & ARMED_FLAG)


@dataclass(frozen=True)
class AutopilotStop:
    """The autopilot took the vehicle back: ``kind`` (disarmed, autopilot_mode,
    autopilot_failsafe, outputs_off) and a sentence with what was seen; ``surface``:
    ArduSub asked for SURFACE."""

    kind: str
    detail: str
    surface: bool = False


class AutopilotState:
    """Armed, mode and status of the autopilot, from its HEARTBEATs and texts.

    ``expect(hb)`` takes the state the flight starts in (armed, in that mode); from then
    on ``heartbeat(hb)`` and ``text(s)`` return an ``AutopilotStop`` at the first sign the
    autopilot took over (None: fly on). ``asked(mode)``: a mode change the daemon itself
    commands, not a takeover."""

    def __init__(self) -> None:
        self.armed = False
        self.mode: int | None = None
        self.status: int | None = None
        self.expected_mode: int | None = None
        self.watching = False

    def update(self, hb: Any) -> None:
        """Note a HEARTBEAT without judging it."""
        self.armed = is_armed(hb)
        self.mode = int(hb.custom_mode)
        self.status = int(hb.system_status)

    def expect(self, hb: Any) -> None:
        """The flight starts now, in the state ``hb`` shows: watch for changes."""
        self.update(hb)
        self.expected_mode = self.mode
        self.watching = True

    def asked(self, mode: int) -> None:
        """The daemon itself switches to ``mode``."""
        self.expected_mode = int(mode)

    def heartbeat(self, hb: Any) -> AutopilotStop | None:
        """Judge one autopilot HEARTBEAT (see the class docstring)."""
        self.update(hb)
        if not self.watching:
            return None
        if not self.armed:
            return AutopilotStop("disarmed", "autopilot disarmed: thrusters neutral")
        mode = int(hb.custom_mode)
        if self.expected_mode is not None and mode != self.expected_mode:
            surface = mode == ARDUSUB_MODE_SURFACE
            return AutopilotStop(
                "autopilot_mode", f"the autopilot switched to {mode_name(mode)} "
                f"(from {mode_name(self.expected_mode)}), not asked by us: its failsafe or "
                "the operator took over; thrusters neutral", surface)
        if self.status in FAILSAFE_STATES:
            return AutopilotStop("autopilot_failsafe", f"the autopilot reports system_status "
                                 f"{FAILSAFE_STATES[self.status]} (a failsafe is active); "
                                 "thrusters neutral")
        return None

    def outputs(self, pwm: list[int]) -> AutopilotStop | None:
        """Judge one SERVO_OUTPUT_RAW report's thruster outputs (us): no pulse on any of them
        (0 us) is the autopilot having cut its outputs, as ArduSub does the moment it is
        disarmed, often before its next 1 Hz HEARTBEAT says so."""
        if not self.watching or not pwm or any(int(p) != 0 for p in pwm):
            return None
        return AutopilotStop("outputs_off", "SERVO_OUTPUT_RAW shows no pulse on any thruster: "
                             "the autopilot cut its outputs (disarmed?); thrusters neutral")

    def text(self, text: str) -> AutopilotStop | None:
        """Judge one autopilot STATUSTEXT: a leak or battery failsafe ends the flight."""
        if not self.watching:
            return None
        t = text.strip("\x00").strip()
        if not t.startswith(FAILSAFE_TEXTS):
            return None
        if t.startswith("Battery") and "low" not in t.lower() and "critical" not in t.lower():
            return None
        return AutopilotStop("autopilot_failsafe", f"the autopilot reports \"{t}\"; "
                             "thrusters neutral")
