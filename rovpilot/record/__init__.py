"""MCAP recording and reading: typed messages, the non-blocking recorder, the numpy reader.

``Recorder`` writes (see ``recorder``), ``LogReader`` / ``read_topics`` read back into
arrays (see ``reader``), ``check_file`` verifies a file (see ``check``). Message types live
in ``messages``; topic names in ``topics``. The contract is documented in docs/logging.md.
"""

from __future__ import annotations

from rovpilot.record.reader import FileReport, LogReader, TopicArrays, expand_run, read_topics
from rovpilot.record.recorder import Recorder, RecorderError

__all__ = [
    "FileReport",
    "LogReader",
    "Recorder",
    "RecorderError",
    "TopicArrays",
    "expand_run",
    "read_topics",
]
