"""The MAVLink side of rovpilot, in one place: transports (TCP client and server, UDP,
serial, pseudo-terminals) on one selectors loop, frame encoding, and the telemetry decoder
that turns autopilot messages into timestamped samples. firmware_sim and the daemon both
use it."""
