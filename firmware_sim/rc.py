"""RC input overrides and servo outputs the way ArduSub handles them.

- RC_CHANNELS_OVERRIDE sets RCIN1..16 (ArduPilot reads 16 channels). Channels 1-8:
  UINT16_MAX = ignore, 0 = release; channels 9-16: 0 or UINT16_MAX = ignore, 65534 =
  release. Any other value overrides the channel and restarts its own timer.
- An override expires RC_OVERRIDE_TIME seconds after that channel was last set
  (0 disables overrides, -1 never expires). With no RC receiver, an RCIN without override
  reads 0.
- SERVOn with function 51-66 (RCIN1-16; 59-66 = RCIN9-16 for thrusters) outputs that
  RCIN value whatever the arming state: 0 means "no pulse". Motor functions (33-40)
  output 1500 us (neutral; ArduSub's mixer is not modelled); others output 0.

Times in seconds of simulated time.
"""

from __future__ import annotations

from collections.abc import Sequence

from firmware_sim.params import SERVO_FUNCTION_MOTOR1, SERVO_FUNCTION_RCIN1

UINT16_MAX = 65535
RELEASE_HIGH = 65534
RC_CHANNELS = 16
SERVO_OUTPUTS = 16
NEUTRAL_US = 1500


class RcInput:
    """RCIN1..16 with per-channel override values and timestamps."""

    def __init__(self) -> None:
        self._value = [0] * RC_CHANNELS
        self._set_at = [0.0] * RC_CHANNELS

    def apply_override(self, channels: Sequence[int], now: float, override_time: float) -> int:
        """Apply an override's channel values (chan1_raw ...; extra entries ignored).
        Returns how many channels were set or released."""
        if override_time == 0.0:
            return 0  # RC_OVERRIDE_TIME = 0 disables overrides
        changed = 0
        values, stamps = self._value, self._set_at
        for i, raw in enumerate(channels[:RC_CHANNELS]):
            if i < 8:
                if raw == UINT16_MAX:
                    continue
                values[i] = int(raw)
            else:
                if raw == 0 or raw == UINT16_MAX:
                    continue
                values[i] = 0 if raw == RELEASE_HIGH else int(raw)
            stamps[i] = now
            changed += 1
        return changed

    def expire(self, now: float, override_time: float) -> None:
        """Drop overrides older than ``override_time`` seconds (-1: never)."""
        if override_time < 0.0:
            return
        for i in range(RC_CHANNELS):
            if self._value[i] and now - self._set_at[i] > override_time:
                self._value[i] = 0

    def channel(self, number: int) -> int:
        """RCIN ``number`` (1-based) in us, 0 = none."""
        return self._value[number - 1]

    def values(self) -> list[int]:
        """RCIN1..16 (us, 0 = none); the live list: do not modify."""
        return self._value


def output_sources(functions: Sequence[int]) -> list[int]:
    """For each SERVOn_FUNCTION: the RCIN index (0-based) it passes through, or -1 for a
    motor function (neutral 1500 us), or -2 for anything else (no pulse)."""
    out = []
    for function in functions[:SERVO_OUTPUTS]:
        if SERVO_FUNCTION_RCIN1 <= function < SERVO_FUNCTION_RCIN1 + RC_CHANNELS:
            out.append(function - SERVO_FUNCTION_RCIN1)
        elif SERVO_FUNCTION_MOTOR1 <= function < SERVO_FUNCTION_MOTOR1 + 8:
            out.append(-1)
        else:
            out.append(-2)
    return out


def servo_outputs(functions: Sequence[int], rc: RcInput) -> list[int]:
    """SERVO1..16 pulse widths (us, 0 = no pulse) for the given SERVOn_FUNCTION values."""
    return outputs_from_sources(output_sources(functions), rc.values())


def outputs_from_sources(sources: Sequence[int], rcin: Sequence[int]) -> list[int]:
    """Pulse widths (us) from ``output_sources`` and RCIN values (us, 0 = none)."""
    return [rcin[i] if i >= 0 else (NEUTRAL_US if i == -1 else 0) for i in sources]
