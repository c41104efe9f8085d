"""Which numeric code paths a process runs, and pinning them so generators reproduce.

numpy chooses its SIMD loops when it is imported, by the CPU it finds (AVX2, AVX-512, ...),
and the float64 transcendental loops (sin, cos, exp, log, ...) of the levels differ in the
last bits. The synthetic world can grow such differences: rock meshes and start poses a
few ulps apart may settle into another pile in MuJoCo (a heap of contacts is a chaotic
system). Measured: `agg sim images --seed 100` made one test split on AVX-512 machines and
another on AVX2 machines (40 and 43 photos showing the calibration ball whole), and on an
AVX-512 machine with numpy's AVX-512 loops disabled it makes the AVX2 machines' copy, figure
for figure. OpenBLAS' kernel choice (SkylakeX or Haswell) changes the meshes' bytes as well,
but not one instance pixel, so it is left alone.

No rclpy and no numpy import here: `pin_portable_simd` must run before numpy is imported.
"""

from __future__ import annotations

import os
import platform
import sys
from collections.abc import MutableMapping
from importlib import metadata

__all__ = ["PORTABLE_SIMD_ENV", "dataset_origin_note", "numeric_platform", "numpy_simd_at_most_avx2", "pin_portable_simd"]

#: numpy's dispatch targets above X86_V3 (AVX2 + FMA), turned off: AVX2 is what the machines
#: of both test-split copies had in common (inferred: the other copy matched numpy's AVX2
#: loops figure for figure; their CPU flags were not recorded). Names numpy does not know, or a
#: CPU does not have, are ignored by numpy, so the same value serves every machine.
PORTABLE_SIMD_ENV = {"NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR"}


def pin_portable_simd(env: MutableMapping[str, str] | None = None) -> bool:
    """Cap numpy's SIMD loops at AVX2 for this process (call before numpy is imported).

    Returns whether the cap is in effect: False when numpy was already imported (its loops
    are chosen) or when the user set NPY_DISABLE_CPU_FEATURES / NPY_ENABLE_CPU_FEATURES
    themselves, which is left as they set it.
    """
    env = os.environ if env is None else env
    if "NPY_DISABLE_CPU_FEATURES" in env or "NPY_ENABLE_CPU_FEATURES" in env:
        return env.get("NPY_DISABLE_CPU_FEATURES") == PORTABLE_SIMD_ENV["NPY_DISABLE_CPU_FEATURES"]
    if "numpy" in sys.modules:
        return False
    env.update(PORTABLE_SIMD_ENV)
    return True


def _numpy_simd_targets() -> list[str] | None:
    """The dispatch targets numpy's loops use in this process; None where this numpy does not
    tell (the attributes are numpy's private API)."""
    try:
        from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
    except ImportError:
        return None
    return [target for target in __cpu_dispatch__ if __cpu_features__.get(target)]


def numpy_simd_at_most_avx2() -> bool:
    """Whether numpy in this process runs no loop above AVX2 (capped, or a CPU without
    AVX-512); False where numpy does not tell, so that a dataset is not vouched for blindly."""
    targets = _numpy_simd_targets()
    return targets is not None and not any(target.startswith(("X86_V4", "AVX512")) for target in targets)


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as cpuinfo:
            for line in cpuinfo:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _version(distribution: str) -> str | None:
    try:
        return metadata.version(distribution)
    except metadata.PackageNotFoundError:
        return None


def numeric_platform() -> dict:
    """What computed a dataset, for its dataset.json: a copy made with other SIMD loops (or
    other library versions) is another, statistically equal, draw of the same seed."""
    return {"machine": platform.machine(), "cpu": _cpu_model(), "numpy": _version("numpy"),
            "numpy_simd": _numpy_simd_targets(), "numpy_simd_at_most_avx2": numpy_simd_at_most_avx2(),
            "mujoco": _version("mujoco"), "open3d": _version("open3d")}


def dataset_origin_note(folder: str | os.PathLike) -> str | None:
    """A warning for an evaluation's dataset that may not be the copy `agg sim` makes now:
    one whose dataset.json (in the folder or, for a folder of datasets, in its subfolders)
    has no platform record (made before the cap) or records AVX-512 loops. None if it is
    fine or is not a generated dataset."""
    import json
    from pathlib import Path

    folder = Path(folder)
    manifests = [folder / "dataset.json"] if (folder / "dataset.json").is_file() else sorted(folder.glob("*/dataset.json"))
    before_cap, avx512 = [], []
    for manifest in manifests:
        try:
            record = json.loads(manifest.read_text()).get("platform")
        except (OSError, ValueError, AttributeError):
            continue  # not ours to judge; the evaluation reports a broken dataset itself
        if record is None:
            before_cap.append(str(manifest.parent))
        elif not record.get("numpy_simd_at_most_avx2", True):
            avx512.append(str(manifest.parent))
    reasons = ([f"{', '.join(before_cap)}: made before dataset.json recorded its numeric platform"] if before_cap else []) + \
              ([f"{', '.join(avx512)}: made with numpy's AVX-512 loops"] if avx512 else [])
    if not reasons:
        return None
    return ("note: " + "; ".join(reasons) + ". The same seed may give another copy now (`agg sim` caps numpy at AVX2 "
            "so that every machine makes the same one): regenerate it to compare figures with docs/results.md")
