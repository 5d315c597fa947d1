"""``MissionFtpServer``: the server side of MAVLink FTP, confined to one mission folder.

No sockets and no clocks: the caller passes each FILE_TRANSFER_PROTOCOL payload addressed
to its component, with the sender's (system, component) and the time, and sends back the
reply payloads (and the notices as STATUSTEXT). Not thread-safe: call it from one thread.

An upload is kept in memory; on TerminateSession it is checked (no holes, within the
limits), validated with the caller's ``validate(name, data)`` and only then written
(temporary file in ``.incoming/``, fsync, atomic rename). A rejected upload is never on
disk; its reason goes back as a NAK and as notices. See docs/ftp.md.
"""

from __future__ import annotations

import contextlib
import errno
import os
import stat
import struct
import tempfile
from collections import Counter, OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from rovpilot.ftp.paths import PathRefused, is_mission_name, is_root, mission_name
from rovpilot.ftp.protocol import (
    MAX_DATA,
    Err,
    FtpDecodeError,
    FtpPacket,
    Op,
    crc32,
    nak_to,
    reply_to,
)

Validator = Callable[[str, bytes], "str | None"]
Sender = tuple[int, int]
Authoriser = Callable[[Sender], "str | None"]  # None: allowed; else the refusal's reason

SEVERITY_ERROR = mavlink.MAV_SEVERITY_ERROR  # severities of the notices
SEVERITY_WARNING = mavlink.MAV_SEVERITY_WARNING
SEVERITY_INFO = mavlink.MAV_SEVERITY_INFO
STAGING_DIR = ".incoming"
MAX_NOTICE_LINES = 5  # a validator's report is cut to this many notices
_CACHE_PER_SENDER = 32  # replies kept per sender for repeated requests
_MAX_SENDERS = 16
_EXPIRE_EVERY_S = 1.0
# Opcodes whose request carries data (a path or file bytes): its size field must match.
_DATA_OPS = frozenset({Op.LIST_DIRECTORY, Op.LIST_DIRECTORY_WITH_TIME, Op.OPEN_FILE_RO,
                       Op.CREATE_FILE, Op.WRITE_FILE, Op.REMOVE_FILE, Op.OPEN_FILE_WO,
                       Op.RENAME, Op.CALC_FILE_CRC32})
# Not answered from the reply cache: a burst is many packets and cheap to redo, and a
# reset must always happen (a new client restarts its sequence numbers at 0).
_UNCACHED_OPS = frozenset({Op.BURST_READ_FILE, Op.RESET_SESSIONS})
# Opcodes that change the library: only a sender the authoriser allows may send them.
_WRITE_OPS = frozenset({Op.CREATE_FILE, Op.OPEN_FILE_WO, Op.REMOVE_FILE, Op.RENAME})


@dataclass
class FtpReply:
    """What one request produced: ``payloads`` (251-byte FILE_TRANSFER_PROTOCOL payloads
    for the sender, in order), ``notices`` ((MAV_SEVERITY, text) for STATUSTEXT to the
    sender) and ``events`` (lines for the log)."""

    payloads: list[bytes] = field(default_factory=list)
    notices: list[tuple[int, str]] = field(default_factory=list)
    events: list[str] = field(default_factory=list)


@dataclass
class _Session:
    sid: int
    sender: Sender
    name: str
    writing: bool
    data: bytearray
    written: bytearray  # one byte per file byte, 1 where a write landed (write sessions)
    last_used: float
    failed: str | None = None
    writes: int = 0  # WriteFile requests that landed
    max_write: int = 0  # the longest of them (bytes)
    tail_end: int = 0  # end offset of the write reaching furthest
    tail_size: int = 0  # and its size


@dataclass
class _Cached:
    request: bytes
    payloads: list[bytes]
    notices: list[tuple[int, str]]
    at: float


class _Refused(Exception):  # noqa: N818 (a NAK being built, not an error)
    def __init__(self, error: Err, notice: str | None = None, errno_value: int | None = None
                 ) -> None:
        super().__init__(notice or error.name)
        self.error, self.notice, self.errno_value = error, notice, errno_value


class MissionFtpServer:
    """MAVLink FTP server confined to one mission folder. No sockets, no clocks: the
    caller passes messages and time."""

    def __init__(self, folder: Path, validate: Validator, *,
                 max_file_bytes: int = 256 * 1024, max_files: int = 1000,
                 session_timeout_s: float = 10.0, max_sessions: int = 4,
                 sessions_per_sender: int = 2, burst_packets: int = 64,
                 authorise_write: Authoriser | None = None) -> None:
        """``authorise_write(sender)`` decides who may create, write, remove or rename
        (None: everyone, for tests and a bench link); anyone may list and read. A sender
        holds at most ``sessions_per_sender`` of the ``max_sessions`` sessions, and an
        authorised sender that finds the table full takes over the longest-idle session
        of a sender that is not authorised."""
        if (max_file_bytes < 1 or max_files < 1 or max_sessions < 1 or burst_packets < 1
                or sessions_per_sender < 1):
            raise ValueError("limits must be at least 1")
        self.sessions_per_sender = min(sessions_per_sender, max_sessions)
        self.authorise_write = authorise_write
        self.folder = Path(folder).resolve()
        self.folder.mkdir(parents=True, exist_ok=True)
        self.validate = validate
        self.max_file_bytes, self.max_files = max_file_bytes, max_files
        self.session_timeout_s, self.max_sessions = session_timeout_s, max_sessions
        self.burst_packets = burst_packets
        self._sessions: dict[int, _Session] = {}
        self._cache: OrderedDict[Sender, OrderedDict[int, _Cached]] = OrderedDict()
        self._next_sid = 0
        self._last_expire: float | None = None
        self._counts: Counter[str] = Counter()
        self._naks: Counter[str] = Counter()
        self._remove_staged()

    # -- public ---------------------------------------------------------------------

    @property
    def stats(self) -> dict[str, object]:
        """Counters: requests, duplicates (answered from the reply cache), ignored, naks
        by error name, files_written, files_rejected, sessions_opened, sessions_expired,
        bytes_written, refused_senders (library changes refused for who sent them),
        sessions_taken_over (from unauthorised senders), and open_sessions."""
        keys = ("requests", "duplicates", "ignored", "files_written", "files_rejected",
                "sessions_opened", "sessions_expired", "bytes_written", "refused_senders",
                "sessions_taken_over")
        out: dict[str, object] = {k: self._counts[k] for k in keys}
        out["naks"] = dict(self._naks)
        out["open_sessions"] = len(self._sessions)
        return out

    def handle(self, payload: bytes, sender: Sender, now: float) -> FtpReply:
        """Answer one FILE_TRANSFER_PROTOCOL payload from ``sender`` (system, component)
        at time ``now`` (s, any monotonic clock). Never raises."""
        payload = bytes(payload)
        self._counts["requests"] += 1
        if self._last_expire is None or now - self._last_expire >= _EXPIRE_EVERY_S:
            self.expire(now)
        try:
            req = FtpPacket.decode(payload)
        except FtpDecodeError as exc:
            self._counts["ignored"] += 1
            return FtpReply(events=[f"ftp: ignored a payload from {sender}: {exc}"])
        if req.opcode in (Op.ACK, Op.NAK):
            self._counts["ignored"] += 1
            return FtpReply(events=[f"ftp: ignored a reply (opcode {req.opcode}) from "
                                    f"{sender}"])
        cacheable = req.opcode not in _UNCACHED_OPS
        if cacheable:
            hit = self._cache.get(sender, {}).get(req.seq)
            if (hit is not None and hit.request == payload
                    and now - hit.at <= self.session_timeout_s):
                self._counts["duplicates"] += 1
                return FtpReply(list(hit.payloads), list(hit.notices),
                                [f"ftp: repeated request seq {req.seq} from {sender}: "
                                 f"reply re-sent"])
        reply = FtpReply()
        try:
            self._dispatch(req, sender, now, reply)
        except _Refused as refused:
            reply.payloads.append(self._nak(req, refused.error, refused.errno_value))
            if refused.notice:
                reply.notices.append((SEVERITY_WARNING, f"ftp: {refused.notice}"))
                reply.events.append(f"ftp: {_op_name(req.opcode)} from {sender}: "
                                    f"{refused.notice}")
        except Exception as exc:  # the server answers whatever happens
            reply.payloads.append(self._nak(req, Err.FAIL))
            reply.events.append(f"ftp: {_op_name(req.opcode)} from {sender} failed: "
                                f"{type(exc).__name__}: {exc}")
        if cacheable:
            self._remember(sender, req.seq, _Cached(payload, list(reply.payloads),
                                                     list(reply.notices), now))
        return reply

    def expire(self, now: float) -> list[str]:
        """Drop sessions idle longer than ``session_timeout_s``, forget old cached
        replies and remove leftover staging files. An idle upload is discarded unless it
        is provably complete (no holes, short last block: only its TerminateSession was
        lost), which is then validated and stored as on TerminateSession. Returns log
        lines (notices have no one to go to)."""
        self._last_expire = now
        events = []
        for sid, session in list(self._sessions.items()):
            if now - session.last_used > self.session_timeout_s:
                del self._sessions[sid]
                self._counts["sessions_expired"] += 1
                if self._provably_complete(session):
                    events.append(f"ftp: session {sid} ({session.name}, {session.sender}) "
                                  f"idle with a complete upload: closing it")
                    done = FtpReply()
                    self._commit(session, done)
                    events += done.events
                    continue
                what = "upload discarded" if session.writing else "read closed"
                events.append(f"ftp: session {sid} ({session.name}, {session.sender}) "
                              f"idle: {what}")
        for sender, entries in list(self._cache.items()):
            for seq, hit in list(entries.items()):
                if now - hit.at > self.session_timeout_s:
                    del entries[seq]
            if not entries:
                del self._cache[sender]
        removed = self._remove_staged()
        if removed:
            events.append(f"ftp: removed {removed} leftover staging file(s)")
        return events

    # -- dispatch -------------------------------------------------------------------

    def _dispatch(self, req: FtpPacket, sender: Sender, now: float, reply: FtpReply) -> None:
        if req.opcode in _DATA_OPS and not req.size_valid:
            raise _Refused(Err.INVALID_DATA_SIZE)
        if req.opcode in _WRITE_OPS:
            why = self._refusal(sender)
            if why is not None:
                self._counts["refused_senders"] += 1
                raise _Refused(Err.FAIL_ERRNO, f"{_op_name(req.opcode)} refused: {why}",
                               errno.EACCES)
        handler = {
            Op.TERMINATE_SESSION: self._terminate,
            Op.RESET_SESSIONS: self._reset,
            Op.LIST_DIRECTORY: self._list,
            Op.LIST_DIRECTORY_WITH_TIME: self._list,
            Op.OPEN_FILE_RO: self._open_ro,
            Op.READ_FILE: self._read,
            Op.BURST_READ_FILE: self._burst_read,
            Op.CREATE_FILE: self._create,
            Op.OPEN_FILE_WO: self._open_wo,
            Op.WRITE_FILE: self._write,
            Op.REMOVE_FILE: self._remove,
            Op.RENAME: self._rename,
            Op.CALC_FILE_CRC32: self._crc,
        }.get(req.opcode)
        if handler is None:  # None, directories, TruncateFile, unknown opcodes
            raise _Refused(Err.UNKNOWN_COMMAND)
        handler(req, sender, now, reply)

    def _nak(self, req: FtpPacket, error: Err, errno_value: int | None = None, **kw: int
             ) -> bytes:
        self._naks[error.name] += 1
        return nak_to(req, error, errno_value=errno_value, **kw).encode()

    def _terminate(self, req: FtpPacket, sender: Sender, now: float, reply: FtpReply
                   ) -> None:
        session = self._own_session(req, sender, now, writing=None)
        del self._sessions[session.sid]
        refused = self._commit(session, reply) if session.writing else None
        if refused is None:
            reply.payloads.append(reply_to(req).encode())
        else:
            reply.payloads.append(self._nak(req, refused[0], refused[1]))

    def _reset(self, req: FtpPacket, sender: Sender, now: float, reply: FtpReply) -> None:
        closed = [sid for sid, s in self._sessions.items() if s.sender == sender]
        for sid in closed:
            del self._sessions[sid]
        self._cache.pop(sender, None)
        if closed:
            reply.events.append(f"ftp: reset from {sender} closed session(s) {closed}")
        reply.payloads.append(reply_to(req).encode())

    def _list(self, req: FtpPacket, sender: Sender, now: float, reply: FtpReply) -> None:
        try:
            root = is_root(req.data)
        except PathRefused as refused:
            raise _Refused(refused.error, f"list {_shown(req.data)}: {refused.reason}"
                           ) from None
        if not root:
            raise _Refused(Err.FILE_NOT_FOUND)
        entries = self._entries()
        if req.offset >= len(entries):
            raise _Refused(Err.EOF)
        with_time = req.opcode == Op.LIST_DIRECTORY_WITH_TIME
        out = bytearray()
        for name, size, mtime in entries[req.offset:]:
            entry = f"F{name}\t{size}" + (f"\t{mtime}" if with_time else "") + "\0"
            if len(out) + len(entry) > MAX_DATA:
                break
            out += entry.encode("ascii")
        reply.payloads.append(reply_to(req, data=bytes(out)).encode())

    def _open_ro(self, req: FtpPacket, sender: Sender, now: float, reply: FtpReply) -> None:
        name = self._name(req, "open")
        data = self._read_file(name)
        session = self._open_session(req, sender, now, name, writing=False, data=data)
        reply.payloads.append(reply_to(req, session=session.sid,
                                       data=struct.pack("<I", len(data))).encode())

    def _read(self, req: FtpPacket, sender: Sender, now: float, reply: FtpReply) -> None:
        session = self._own_session(req, sender, now, writing=False)
        if req.offset >= len(session.data):
            raise _Refused(Err.EOF)
        count = req.size if 0 < req.size <= MAX_DATA else MAX_DATA
        chunk = bytes(session.data[req.offset:req.offset + count])
        reply.payloads.append(reply_to(req, data=chunk).encode())

    def _burst_read(self, req: FtpPacket, sender: Sender, now: float, reply: FtpReply
                    ) -> None:
        session = self._own_session(req, sender, now, writing=False)
        data = session.data
        count = req.size if 0 < req.size <= MAX_DATA else MAX_DATA
        offset = req.offset
        for step in range(1, self.burst_packets + 1):
            if offset >= len(data):
                reply.payloads.append(self._nak(req, Err.EOF, offset=offset,
                                                seq_step=step, burst_complete=1))
                return
            chunk = bytes(data[offset:offset + count])
            last = step == self.burst_packets or offset + len(chunk) >= len(data)
            reply.payloads.append(reply_to(req, data=chunk, offset=offset, seq_step=step,
                                           burst_complete=int(last)).encode())
            offset += len(chunk)
            if last:
                return

    def _create(self, req: FtpPacket, sender: Sender, now: float, reply: FtpReply) -> None:
        name = self._name(req, "create")
        if not (self.folder / name).exists() and self._file_count() >= self.max_files:
            raise _Refused(Err.FAIL, f"create {name}: the mission folder already holds "
                                     f"{self.max_files} files (the limit)")
        session = self._open_session(req, sender, now, name, writing=True, data=b"")
        reply.payloads.append(reply_to(req, session=session.sid).encode())

    def _open_wo(self, req: FtpPacket, sender: Sender, now: float, reply: FtpReply) -> None:
        name = self._name(req, "open for writing")
        data = self._read_file(name)
        session = self._open_session(req, sender, now, name, writing=True, data=data)
        reply.payloads.append(reply_to(req, session=session.sid).encode())

    def _write(self, req: FtpPacket, sender: Sender, now: float, reply: FtpReply) -> None:
        session = self._own_session(req, sender, now, writing=True)
        if session.failed:
            raise _Refused(Err.FAIL)
        end = req.offset + req.size
        if end > self.max_file_bytes:
            session.failed = (f"{session.name}: upload larger than {self.max_file_bytes} "
                              f"bytes (the limit)")
            raise _Refused(Err.FAIL, session.failed)
        if end > len(session.data):
            grow = end - len(session.data)
            session.data += bytes(grow)
            session.written += bytes(grow)
        session.data[req.offset:end] = req.data
        session.written[req.offset:end] = b"\1" * req.size
        session.writes += 1
        session.max_write = max(session.max_write, req.size)
        if end >= session.tail_end:
            session.tail_end, session.tail_size = end, req.size
        reply.payloads.append(reply_to(req).encode())

    def _remove(self, req: FtpPacket, sender: Sender, now: float, reply: FtpReply) -> None:
        name = self._name(req, "remove")
        self._regular_file(name)
        try:
            os.unlink(self.folder / name)
        except OSError as exc:
            raise _Refused(Err.FAIL_ERRNO, f"remove {name}: {exc.strerror}",
                           exc.errno or errno.EIO) from None
        reply.events.append(f"ftp: {sender} removed {name}")
        reply.payloads.append(reply_to(req).encode())

    def _rename(self, req: FtpPacket, sender: Sender, now: float, reply: FtpReply) -> None:
        old_raw, sep, new_raw = req.data.partition(b"\0")
        if not sep or not new_raw.strip(b"\0"):
            raise _Refused(Err.FAIL, "rename needs two names: old\\0new")
        try:
            old, new = mission_name(old_raw), mission_name(new_raw)
        except PathRefused as refused:
            raise _Refused(refused.error, f"rename: {refused.reason}") from None
        self._regular_file(old)
        source, target = self.folder / old, self.folder / new
        if os.path.lexists(target):
            raise _Refused(Err.FILE_EXISTS)
        try:
            try:  # link + unlink: never replaces a file that appears meanwhile
                os.link(source, target, follow_symlinks=False)
            except FileExistsError:
                raise _Refused(Err.FILE_EXISTS) from None
            except OSError:  # a file system without hard links
                os.rename(source, target)
            else:
                os.unlink(source)
        except OSError as exc:
            raise _Refused(Err.FAIL_ERRNO, f"rename {old}: {exc.strerror}",
                           exc.errno or errno.EIO) from None
        reply.events.append(f"ftp: {sender} renamed {old} to {new}")
        reply.payloads.append(reply_to(req).encode())

    def _crc(self, req: FtpPacket, sender: Sender, now: float, reply: FtpReply) -> None:
        name = self._name(req, "crc")
        data = self._read_file(name)
        reply.payloads.append(reply_to(req, data=struct.pack("<I", crc32(data))).encode())

    # -- uploads --------------------------------------------------------------------

    def _commit(self, session: _Session, reply: FtpReply) -> tuple[Err, int | None] | None:
        """Check, validate and store a finished upload. Returns None when stored, else
        the NAK (error, errno); notices and events go to ``reply``."""
        name, data = session.name, bytes(session.data)
        reason = session.failed
        quiet = reason is not None  # its notice went with the write that failed
        if reason is None:
            hole = session.written.find(0)
            if hole >= 0:
                end = session.written.find(1, hole)
                reason = (f"{name}: incomplete upload: bytes {hole}..{end - 1} of "
                          f"{len(data)} were never written")
        return self._accept(name, data, session.sender, reason, quiet, reply)

    def upload(self, name: str, data: bytes, sender: Sender, *, authorised: bool = False
               ) -> tuple[FtpReply, bool]:
        """A whole file from another front end (the service's web page): the name, the
        write authorisation (skipped when the caller has ``authorised`` it), the size and
        file-count limits, the validator and the atomic store of an FTP upload. Returns
        the reply (notices: the reasons) and whether the file was stored."""
        reply = FtpReply()
        reason: str | None = None
        try:
            name = mission_name(name.encode("utf-8", "replace"))
        except PathRefused as refused:
            reason = f"{name}: {refused.reason}"
        if reason is None and not authorised:
            reason = self._refusal(sender)
        if reason is None and len(data) > self.max_file_bytes:
            reason = f"{name}: upload larger than {self.max_file_bytes} bytes (the limit)"
        self._counts["web_uploads"] += 1
        return reply, self._accept(name, data, sender, reason, False, reply, 100) is None

    def _accept(self, name: str, data: bytes, sender: Sender, reason: str | None,
                quiet: bool, reply: FtpReply, notice_lines: int = MAX_NOTICE_LINES
                ) -> tuple[Err, int | None] | None:
        """Validate and store a complete upload (``reason``: a refusal found already;
        at most ``notice_lines`` of the validator's lines become notices)."""
        if (reason is None and not (self.folder / name).exists()
                and self._file_count() >= self.max_files):
            reason = f"{name}: the mission folder already holds {self.max_files} files"
        if reason is None:
            try:
                reason = self.validate(name, data)
            except Exception as exc:
                reason = f"{name}: validator failed: {type(exc).__name__}: {exc}"
        if reason is not None:
            self._counts["files_rejected"] += 1
            lines = [line for line in str(reason).splitlines() if line.strip()] or [name]
            if not quiet:
                shown = lines[:notice_lines]
                if len(lines) > notice_lines:
                    shown.append(f"{name}: ... {len(lines) - notice_lines} more")
                reply.notices += [(SEVERITY_ERROR, f"rejected {name}")]
                reply.notices += [(SEVERITY_ERROR, line) for line in shown]
            reply.events.append(f"ftp: rejected upload of {name} from {sender} "
                                f"({len(data)} bytes): {lines[0]}")
            return Err.FAIL, None
        try:
            self._store(name, data)
        except OSError as exc:
            self._counts["files_rejected"] += 1
            reply.notices.append((SEVERITY_ERROR, f"{name}: cannot store: {exc.strerror}"))
            reply.events.append(f"ftp: storing {name} failed: {exc}")
            return Err.FAIL_ERRNO, exc.errno or errno.EIO
        self._counts["files_written"] += 1
        self._counts["bytes_written"] += len(data)
        reply.notices.append((SEVERITY_INFO, f"stored {name} ({len(data)} bytes)"))
        reply.events.append(f"ftp: stored {name} ({len(data)} bytes) from {sender}")
        return None

    @staticmethod
    def _provably_complete(session: _Session) -> bool:
        """Whether an upload holds the whole file although its TerminateSession never
        came: written without holes, and its last block is shorter than its longest one
        (clients write fixed-size blocks, so only the final one is short)."""
        return (session.writing and session.writes > 0 and session.failed is None
                and session.written.find(0) < 0 and session.tail_size < session.max_write)

    def _store(self, name: str, data: bytes) -> None:
        staging = self.folder / STAGING_DIR
        if staging.is_symlink():
            raise OSError(errno.ELOOP, "staging folder is a symbolic link", str(staging))
        staging.mkdir(exist_ok=True)
        fd, temp = tempfile.mkstemp(dir=staging, prefix="upload-", suffix=".part")
        try:
            with os.fdopen(fd, "wb") as stream:
                stream.write(data)
                stream.flush()
                os.fsync(stream.fileno())
            os.replace(temp, self.folder / name)
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(temp)
            raise

    def _remove_staged(self) -> int:
        staging = self.folder / STAGING_DIR
        if staging.is_symlink() or not staging.is_dir():
            return 0
        removed = 0
        for leftover in staging.glob("upload-*.part"):
            with contextlib.suppress(OSError):
                leftover.unlink()
                removed += 1
        return removed

    # -- sessions -------------------------------------------------------------------

    def _open_session(self, req: FtpPacket, sender: Sender, now: float, name: str, *,
                      writing: bool, data: bytes) -> _Session:
        sid = req.session
        stale = self._sessions.get(sid)
        if stale is not None and stale.sender == sender:
            # the client reuses an id it holds: it has forgotten that session
            del self._sessions[sid]
        held = sum(1 for s in self._sessions.values() if s.sender == sender)
        if held >= self.sessions_per_sender:
            raise _Refused(Err.NO_SESSIONS_AVAILABLE,
                           f"sender {sender[0]}/{sender[1]} already holds {held} sessions "
                           f"(at most {self.sessions_per_sender} each); close one, or wait "
                           f"{self.session_timeout_s:g} s for it to expire")
        if len(self._sessions) >= self.max_sessions:
            self._make_room(sender)
        if sid in self._sessions:  # another client holds the id the request carries
            sid = self._free_sid()
        session = _Session(sid, sender, name, writing, bytearray(data),
                           bytearray(b"\1" * len(data)) if writing else bytearray(), now)
        self._sessions[sid] = session
        self._counts["sessions_opened"] += 1
        return session

    def _refusal(self, sender: Sender) -> str | None:
        return None if self.authorise_write is None else self.authorise_write(sender)

    def _make_room(self, sender: Sender) -> None:
        """Free a session for ``sender`` when the table is full: an authorised sender
        takes over the longest-idle session of an unauthorised one; otherwise refuse."""
        strangers = [s for s in self._sessions.values()
                     if self.authorise_write is not None and self._refusal(s.sender)]
        if self._refusal(sender) is None and strangers:
            victim = min(strangers, key=lambda s: s.last_used)
            del self._sessions[victim.sid]
            self._counts["sessions_taken_over"] += 1
            return
        raise _Refused(Err.NO_SESSIONS_AVAILABLE,
                       f"no session free: all {self.max_sessions} are held by other "
                       f"senders; try again within {self.session_timeout_s:g} s")

    def _free_sid(self) -> int:
        for _ in range(256):
            sid, self._next_sid = self._next_sid, (self._next_sid + 1) % 256
            if sid not in self._sessions:
                return sid
        raise _Refused(Err.NO_SESSIONS_AVAILABLE)  # pragma: no cover (max_sessions < 256)

    def _own_session(self, req: FtpPacket, sender: Sender, now: float,
                     writing: bool | None) -> _Session:
        session = self._sessions.get(req.session)
        if (session is None or session.sender != sender
                or (writing is not None and session.writing != writing)):
            raise _Refused(Err.INVALID_SESSION)
        session.last_used = now
        return session

    def _remember(self, sender: Sender, seq: int, entry: _Cached) -> None:
        entries = self._cache.get(sender)
        if entries is None:
            entries = self._cache[sender] = OrderedDict()
            while len(self._cache) > _MAX_SENDERS:
                self._cache.popitem(last=False)
        self._cache.move_to_end(sender)
        entries[seq] = entry
        entries.move_to_end(seq)
        while len(entries) > _CACHE_PER_SENDER:
            entries.popitem(last=False)

    # -- files ----------------------------------------------------------------------

    def _name(self, req: FtpPacket, verb: str) -> str:
        try:
            return mission_name(req.data)
        except PathRefused as refused:
            raise _Refused(refused.error, f"{verb} {_shown(req.data)}: {refused.reason}"
                           ) from None

    def _regular_file(self, name: str) -> os.stat_result:
        try:
            info = os.lstat(self.folder / name)
        except FileNotFoundError:
            raise _Refused(Err.FILE_NOT_FOUND) from None
        except OSError as exc:
            raise _Refused(Err.FAIL_ERRNO, f"{name}: {exc.strerror}",
                           exc.errno or errno.EIO) from None
        if stat.S_ISLNK(info.st_mode):
            raise _Refused(Err.FILE_PROTECTED, f"{name}: symbolic links are not served")
        if not stat.S_ISREG(info.st_mode):
            raise _Refused(Err.FILE_PROTECTED, f"{name}: not a regular file")
        return info

    def _read_file(self, name: str) -> bytes:
        info = self._regular_file(name)
        if info.st_size > self.max_file_bytes:
            raise _Refused(Err.FAIL, f"{name}: larger than {self.max_file_bytes} bytes")
        try:
            fd = os.open(self.folder / name, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0))
            with os.fdopen(fd, "rb") as stream:
                data = stream.read(self.max_file_bytes + 1)
        except OSError as exc:
            raise _Refused(Err.FAIL_ERRNO, f"{name}: {exc.strerror}",
                           exc.errno or errno.EIO) from None
        if len(data) > self.max_file_bytes:
            raise _Refused(Err.FAIL, f"{name}: larger than {self.max_file_bytes} bytes")
        return data

    def _entries(self) -> list[tuple[str, int, int]]:
        out = []
        with os.scandir(self.folder) as scan:
            for entry in scan:
                if not is_mission_name(entry.name) or entry.is_symlink():
                    continue
                if not entry.is_file(follow_symlinks=False):
                    continue
                info = entry.stat(follow_symlinks=False)
                out.append((entry.name, info.st_size, int(info.st_mtime)))
        out.sort()
        return out

    def _file_count(self) -> int:
        return len(self._entries())


def _op_name(opcode: int) -> str:
    try:
        return Op(opcode).name
    except ValueError:
        return f"opcode {opcode}"


def _shown(raw: bytes) -> str:
    """A client's path for a notice: printable ASCII, at most 40 characters."""
    text = "".join(c if 32 <= ord(c) < 127 else "?" for c in raw.rstrip(b"\0").decode(
        "latin-1"))
    return repr(text[:40] + ("..." if len(text) > 40 else ""))
