"""Which MCAP files a command's LOG arguments name, checked before any work starts.

A LOG is a file, a run folder (``*.mcap`` inside), a run name ``NAME.mcap`` standing for
``NAME_NNNN.mcap``, or a folder of run folders such as ``logs/`` (its newest run, or every
run newest first). What cannot be used at all (no such file, not MCAP, empty) is a
``UserError`` (exit 2); damage found while reading is the command's own business.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence
from pathlib import Path

from rovpilot.cli.common import UserError, plural


def run_folders(directory: Path) -> list[Path]:
    """Sub-folders of ``directory`` holding ``*.mcap`` files, newest first (by the
    modification time of their newest file)."""
    found: list[tuple[float, Path]] = []
    for sub in directory.iterdir():
        if not sub.is_dir():
            continue
        files = list(sub.glob("*.mcap"))
        if files:
            found.append((max(f.stat().st_mtime for f in files), sub))
    return [p for _, p in sorted(found, key=lambda tp: (-tp[0], str(tp[1])))]


def _check_files(files: Sequence[Path]) -> None:
    from rovpilot.record.reader import LogReadError, check_magic

    readable = [p for p in files if p.stat().st_size > 0]
    if not readable:
        raise UserError(f"{files[0]}: empty file, not an MCAP log")
    for path in readable:
        try:
            check_magic(path)
        except LogReadError as exc:
            raise UserError(str(exc)) from None


def resolve_runs(items: Sequence[str], *, all_runs: bool = False,
                 what: str = "LOG") -> list[list[Path]]:
    """The runs named by ``items``: one list of files per run. Files, run folders and run
    names together make one run; each folder of run folders adds its newest run (every
    run, newest first, with ``all_runs``). Raises ``UserError`` for what cannot be read."""
    from rovpilot.record.reader import LogReadError, expand_run

    single: list[Path] = []
    runs: list[list[Path]] = []
    for item in items:
        p = Path(item)
        if p.is_dir() and not any(p.glob("*.mcap")):
            folders = run_folders(p)
            if not folders:
                raise UserError(f"{p}: no MCAP files and no run folders in this directory")
            chosen = folders if all_runs else folders[:1]
            if not all_runs and len(folders) > 1:
                print(f"{p}: {plural(len(folders), 'run folder')}; using the newest, "
                      f"{folders[0].name} (--all-runs for every one)", file=sys.stderr)
            for folder in chosen:
                files = sorted(folder.glob("*.mcap"))
                _check_files(files)
                runs.append(files)
            continue
        if not p.exists() and p.suffix != ".mcap":
            raise UserError(f"{p}: no such file or directory")
        try:
            files = expand_run([p])
        except LogReadError:
            raise UserError(f"{p}: no such file, and no rolled parts "
                            f"{p.stem}_NNNN.mcap beside it") from None
        if p.is_file() and not os.access(p, os.R_OK):
            raise UserError(f"{p}: not readable")
        _check_files(files)
        single.extend(files)
    if single:
        runs.insert(0, single)
    if not runs:
        raise UserError(f"no {what} given")
    return runs
