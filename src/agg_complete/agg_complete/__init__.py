"""3D shape completion, shape percentage, 3D morphology and stockpile reports."""
