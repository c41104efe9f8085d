"""Conventions shared by real and simulated rigs."""

from __future__ import annotations

__all__ = ["THREE_VIEW_AXES"]

#: Three-camera rig (seed ch. 4): the image axes (u to the right, v down) of each view in the
#: rig frame (x along the belt, y across it, z up). The reconstruction takes this layout as
#: a parameter; the simulated conveyor rig is built to it.
THREE_VIEW_AXES: dict[str, tuple[str, str]] = {"top": ("+x", "-y"), "front": ("+x", "-z"), "side": ("+y", "-z")}
