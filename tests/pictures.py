"""What a written figure must be, beyond a file: a picture with something drawn on it."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def assert_picture(path, min_size=(300, 300), min_colors: int = 16, min_ink: float = 0.01):
    """Assert that `path` is a PNG at least `min_size` (width, height) pixels, with at least
    `min_colors` distinct colours and at least a fraction `min_ink` of pixels that are not
    the background (the most common colour): a blank, single-colour or tiny image fails.

    Returns:
        The image as an (height, width, channels) float array, for further checks."""
    from matplotlib import image

    path = Path(path)
    assert path.is_file(), f"{path} was not written"
    with path.open("rb") as f:
        assert f.read(8) == b"\x89PNG\r\n\x1a\n", f"{path} is not a PNG"
    img = image.imread(path)
    h, w = img.shape[:2]
    assert w >= min_size[0] and h >= min_size[1], f"{path}: {w} x {h} pixels"
    pixels = np.round(img.reshape(h * w, -1) * 255).astype(np.uint8)
    colors, counts = np.unique(pixels, axis=0, return_counts=True)
    assert len(colors) >= min_colors, f"{path}: {len(colors)} colours"
    ink = 1.0 - counts.max() / counts.sum()
    assert ink >= min_ink, f"{path}: {ink:.2%} of the pixels differ from the background"
    return img
