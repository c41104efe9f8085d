"""Users' input files named on the command line: a folder (its files, not its subfolders), a
file, or a glob; in natural name order (numbers as numbers: scan_2 before scan_10)."""

from __future__ import annotations

import glob
import re
from pathlib import Path

__all__ = ["files_named", "natural_key"]


def natural_key(path: Path):
    return [int(part) if part.isdigit() else part.lower() for part in re.split(r"(\d+)", path.name)]


def files_named(pattern: str, suffixes: tuple[str, ...]) -> list[Path]:
    """The files of `pattern` whose suffix is one of `suffixes` (any case), in natural order;
    a file named on its own is kept whatever its suffix (its reader names the problem)."""
    path = Path(pattern)
    if path.is_dir():
        files = [p for p in path.iterdir() if p.is_file() and p.suffix.lower() in suffixes]
    elif path.is_file():
        files = [path]
    else:
        files = [Path(p) for p in glob.glob(pattern, recursive=True)
                 if Path(p).is_file() and Path(p).suffix.lower() in suffixes]
    return sorted(files, key=natural_key)
