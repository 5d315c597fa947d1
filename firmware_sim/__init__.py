"""firmware_sim: a simulated ArduSub-like autopilot speaking MAVLink, for SITL tests."""
