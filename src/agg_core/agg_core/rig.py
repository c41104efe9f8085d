"""Conventions shared by real and simulated rigs."""

from __future__ import annotations

__all__ = ["CONVEYOR_BALL_DIAMETER_M", "MARKER_BLUE_RED_M", "MARKER_HEIGHT_M", "STOCKPILE_BALL_DIAMETER_M",
           "THREE_VIEW_AXES"]

#: The seed's scale references. The blue calibration ball of stockpile photos and orbits (ch. 5,
#: 6): 2.25 in.
STOCKPILE_BALL_DIAMETER_M = 0.05715
#: The white ball of the three-camera conveyor rig (ch. 4): 1.5 in.
CONVEYOR_BALL_DIAMETER_M = 0.0381
#: The field marker layout (ch. 6, 10): three crossed blocks, blue to red this far apart (blue
#: to yellow on the diagonal of the square they span), each cross this high above the ground.
MARKER_BLUE_RED_M = 1.6
MARKER_HEIGHT_M = 0.10

#: Three-camera rig (seed ch. 4): the image axes (u to the right, v down) of each view in the
#: rig frame (x along the belt, y across it, z up). The reconstruction takes this layout as
#: a parameter; the simulated conveyor rig is built to it.
THREE_VIEW_AXES: dict[str, tuple[str, str]] = {"top": ("+x", "-y"), "front": ("+x", "-z"), "side": ("+y", "-z")}
