"""Process measurements for load tests and benchmarks."""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["resident_kib", "memory_report"]


def resident_kib(pid: int) -> int:
    """Resident set size of a process (VmRSS, KiB); 0 once it is gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except (FileNotFoundError, ProcessLookupError):
        pass
    return 0


def memory_report(samples_kib: list[int], warm_index: int | None) -> dict:
    """RSS after warm-up, at the end and at most (MiB), and the growth between them (%).

    A node handling 1.2 MP triplets swings by tens of MiB between one message and the next,
    so a single sample at the end against a single one after warm-up reads a dip or a peak
    as a leak (or hides one). The growth compares the median of the first quarter of the
    post-warm-up samples with the median of the last quarter: a leak moves both windows
    apart, the swings move neither. `warm_index` is the first post-warm-up sample (None: no
    warm-up was reached, growth unknown)."""
    samples = [s for s in samples_kib[warm_index:] if s > 0] if warm_index is not None else []
    if len(samples) < 4:
        return {"rss_mib": {"after_warmup": 0.0, "end": 0.0, "max": max(samples_kib, default=0) / 1024},
                "rss_growth_pct": None}
    quarter = len(samples) // 4
    first, last = float(np.median(samples[:quarter])), float(np.median(samples[-quarter:]))
    return {"rss_mib": {"after_warmup": first / 1024, "end": last / 1024, "max": max(samples) / 1024},
            "rss_growth_pct": 100.0 * (last / first - 1.0)}
