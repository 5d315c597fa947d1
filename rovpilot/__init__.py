"""rovpilot: companion-computer autopilot for underwater cleaning ROVs.

Frames and units everywhere: NED world frame, FRD body frame, SI units, radians inside
(degrees only in files meant for people). See docs/ and the architecture notes in README.
"""

__version__ = "0.1.0"
