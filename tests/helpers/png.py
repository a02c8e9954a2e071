"""Checks of the station pictures (PNG files) the CLI writes."""

from __future__ import annotations

import struct
from pathlib import Path

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
STATION_SCREEN = (1920, 1080)  # pixels: the size every picture is drawn for


def png_size(path: Path) -> tuple[int, int]:
    """(width, height) from the PNG header; asserts the file is a PNG."""
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE, f"{path} is not a PNG"
    assert data[12:16] == b"IHDR"
    width, height = struct.unpack(">II", data[16:24])
    return width, height


def assert_station_picture(path: Path) -> None:
    """A PNG of the station screen's size and of a plausible file size (not blank, not huge)."""
    assert path.is_file(), path
    assert png_size(path) == STATION_SCREEN
    assert 30_000 < path.stat().st_size < 2_000_000


def png_pixels(path: Path):
    """The picture's RGB pixels, ndarray of shape (height, width, 3), uint8."""
    import numpy as np
    from PIL import Image

    with Image.open(path) as image:
        return np.asarray(image.convert("RGB"))


def colour_count(pixels, colour: str) -> int:
    """How many pixels are exactly ``colour`` (``"#rrggbb"``)."""
    import numpy as np

    rgb = np.array([int(colour[i:i + 2], 16) for i in (1, 3, 5)], dtype=np.uint8)
    return int(np.all(pixels == rgb, axis=-1).sum())
