"""3D instance segmentation of stockpile point clouds."""
