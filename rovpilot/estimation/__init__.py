"""State estimation: vehicle pose and velocity from the telemetry an ArduSub companion gets."""

from rovpilot.estimation.navigator import EstimatorConfig, Navigator

__all__ = ["EstimatorConfig", "Navigator"]
