"""The per-period control chain shared by the in-process simulator and the daemon."""

from rovpilot.pilot.step import ControlStep, StepOutput

__all__ = ["ControlStep", "StepOutput"]
