"""Process measurements for load tests and benchmarks."""

from __future__ import annotations

from pathlib import Path

__all__ = ["resident_kib"]


def resident_kib(pid: int) -> int:
    """Resident set size of a process (VmRSS, KiB); 0 once it is gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except (FileNotFoundError, ProcessLookupError):
        pass
    return 0
