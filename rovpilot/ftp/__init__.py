"""MAVLink FTP for the daemon: a server confined to one mission folder (``server``), its
payload codec (``protocol``), the path rules (``paths``) and a mission validator for it
(``validate``). Sockets and clocks stay with the caller. See docs/ftp.md."""

from rovpilot.ftp.server import FtpReply, MissionFtpServer

__all__ = ["FtpReply", "MissionFtpServer"]
