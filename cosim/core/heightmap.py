"""A terrain height map a user brings: read from ``.npy`` or a 16-bit PNG, handed to the plant FMU.

The array's element ``[j, i]`` (row j, column i) is the height of the ground at
the inertial point ``(x0 + i cell, y0 + j cell)``, z up (SI): rows run along +y,
columns along +x. A PNG's first (top) row is row 0. Heights are
``offset + scale * value`` with the file's values (``.npy``: any real dtype,
normally metres with scale 1; PNG: 16-bit grey levels 0..65535, e.g. scale 1e-4 m
per level). Between elements the plant samples the surface bilinearly.

The plant reads the map from its resources directory as ``heightmap.bin``
(``RESOURCE``), in the layout of ``fmus/runtime/cosim_heightmap.c``:
``b"RCHMAP01"``, int32 nx, ny, float64 cell, x0, y0, float64 heights row-major
in j, all little-endian.
"""

from __future__ import annotations

import dataclasses
import struct
from pathlib import Path

import numpy as np

RESOURCE = "heightmap.bin"
MAGIC = b"RCHMAP01"
MAX_SIDE = 100_000


class HeightmapError(ValueError):
    """A height map file that cannot be used (the message says why, without the path)."""


@dataclasses.dataclass(frozen=True)
class Heightmap:
    heights: np.ndarray                 # (ny, nx) m
    cell: float                         # m
    origin: tuple[float, float]         # m, inertial (x0, y0) of element [0, 0]

    def to_resource(self) -> bytes:
        """The bytes of ``heightmap.bin``."""
        ny, nx = self.heights.shape
        head = MAGIC + struct.pack("<ii3d", nx, ny, self.cell, *self.origin)
        return head + np.ascontiguousarray(self.heights, dtype="<f8").tobytes()

    def height(self, x: float, y: float) -> float:
        """Bilinear height at (x, y), the edge values beyond the map (as the plant samples)."""
        ny, nx = self.heights.shape
        u = min(max((x - self.origin[0]) / self.cell, 0.0), nx - 1.0)
        v = min(max((y - self.origin[1]) / self.cell, 0.0), ny - 1.0)
        i, j = min(int(u), nx - 2), min(int(v), ny - 2)
        fx, fy = u - i, v - j
        z = self.heights
        return float((z[j, i] * (1 - fx) + z[j, i + 1] * fx) * (1 - fy)
                     + (z[j + 1, i] * (1 - fx) + z[j + 1, i + 1] * fx) * fy)


def read_heights(path: Path) -> np.ndarray:
    """The raw values of a ``.npy`` (2-D, real) or PNG (16-bit grey) file as float64."""
    path = Path(path)
    if not path.is_file():
        raise HeightmapError("no such file")
    suffix = path.suffix.lower()
    if suffix == ".npy":
        try:
            values = np.load(path, allow_pickle=False)
        except (ValueError, OSError, EOFError) as err:
            raise HeightmapError(f"not a readable .npy array ({err})") from None
        if not np.issubdtype(values.dtype, np.number) or np.iscomplexobj(values):
            raise HeightmapError(f"holds {values.dtype} values, not real numbers")
    elif suffix == ".png":
        values = _png_levels(path)
    else:
        raise HeightmapError("is neither a .npy array nor a .png image")
    if values.ndim != 2 or min(values.shape) < 2 or max(values.shape) > MAX_SIDE:
        raise HeightmapError(f"has shape {values.shape}, expected 2-D with 2 to {MAX_SIDE} "
                             "elements per side")
    values = values.astype(np.float64)
    if not np.all(np.isfinite(values)):
        raise HeightmapError("holds values that are not finite")
    return values


def _png_levels(path: Path) -> np.ndarray:
    from PIL import Image, UnidentifiedImageError
    try:
        with Image.open(path) as image:
            if image.mode not in ("I;16", "I;16B", "I;16L", "I"):
                raise HeightmapError(f"is a PNG in mode {image.mode}, not 16-bit grey")
            return np.array(image, dtype=np.float64)
    except (UnidentifiedImageError, OSError) as err:
        raise HeightmapError(f"not a readable PNG ({err})") from None


def load_heightmap(path: Path, cell: float, origin: tuple[float, float], scale: float = 1.0,
                   offset: float = 0.0) -> Heightmap:
    """The height map of ``path`` (``offset + scale * value``, m)."""
    return Heightmap(offset + scale * read_heights(path), float(cell),
                     (float(origin[0]), float(origin[1])))
