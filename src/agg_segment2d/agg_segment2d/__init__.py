"""Image segmentation of single rocks and stockpile photos, 2D morphology, gradation."""
