"""The coded marker: its ring code, its geometry, and its image.

The marker follows Zhang et al. (Sensors 2018, section 2.1): a filled centre
disc (the "marking point", whose centre is the measured point), an outer ring
of small dots each carrying one bit, and an extra *initial point* outside the
ring. The ring position nearest to the initial point is the start of the code;
bits are read counter-clockwise from there.

Geometry (marker coordinates)
-----------------------------
Marker coordinates are 2-D, in units of the marker's outer radius ``R`` (the
marker and its quiet zone fit in the unit disc), as the marker is *printed and
seen from its front*: ``x_m`` to the right, ``y_m`` up. On a target the printed
"up" points along +x_W (away from an approaching aircraft) and "right" along
+y_W, so that a marker centred at ``(X, Y)`` with outer radius ``R`` metres and
along-track stretch ``s`` occupies ``p_W = (X + s R y_m, Y + R x_m, 0)`` (see
:mod:`landsim.target`). Bit ``k`` (k = 0 .. n_bits-1) sits on the ring at the
angle ``pi/2 + 2 pi k / n_bits`` measured counter-clockwise from ``+x_m``: bit 0
at the top, next to the initial point, then counter-clockwise as seen from the
front (from above, for a target lying on the ground). A 1 bit is a dot, a 0 bit
is no dot.

Polarity: white marks on a black background (like retro-reflective coded
targets, and like white paint on a black-painted panel on a runway).

The code
--------
``CODE_BITS = 14`` ring positions. The valid codewords are chosen so that
neither one misread bit nor a wrong start point (any cyclic rotation) turns a
valid ID into another valid ID: for every pair of valid codewords ``a != b``
and every rotation ``k``, ``hamming(a, rot(b, k)) >= 3``, and for every
codeword ``hamming(a, rot(a, k)) >= 3`` for ``k = 1 .. 13`` (so its start is
recoverable from the code alone, too). Hence one bit error is corrected and
two are detected, with or without the initial point.

Construction (deterministic): scan the integers 0 .. 2**14 - 1 in increasing
order and accept a word if it is at distance >= 3 from all its own non-trivial
rotations and from every rotation of every word accepted before. This greedy
"lexicode" scan yields 41 codewords, each the smallest member of its rotation
class. The integer value of a word is ``sum(bit_k << k)``: bit 0 (read first,
at the start point) is the least significant bit. A marker's ID is the index
of its codeword in this table (the paper's "coded value" 5, 7, 10, 13, 15 are
IDs in this sense). The table is committed as ``targets/code_table_14bit.csv``
(:func:`write_code_table`), and tests check the file against this code.
"""

from __future__ import annotations

import csv
import functools
import io
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from landsim.fileio import write_atomic

__all__ = [
    "CODE_BITS",
    "MIN_DISTANCE",
    "MarkerGeometry",
    "DEFAULT_GEOMETRY",
    "CodeMatch",
    "code_table",
    "n_ids",
    "codeword",
    "code_bits",
    "bits_to_word",
    "rotate_word",
    "hamming",
    "min_rotation_distance",
    "identify",
    "ring_points",
    "start_point",
    "paint_marker",
    "marker_image",
    "write_code_table",
]

#: Number of ring positions (bits) of a marker.
CODE_BITS = 14
#: Minimum Hamming distance over all cyclic rotations guaranteed by the table.
MIN_DISTANCE = 3


# --------------------------------------------------------------------------- code


def rotate_word(word: int, k: int, n_bits: int = CODE_BITS) -> int:
    """The word read with its start moved ``k`` positions along the ring:
    bit ``i`` of the result is bit ``(i + k) mod n_bits`` of ``word``."""
    k %= n_bits
    mask = (1 << n_bits) - 1
    return ((word >> k) | (word << (n_bits - k))) & mask


def hamming(a: int, b: int) -> int:
    """Number of differing bits between two words."""
    return int(bin(a ^ b).count("1"))


def _rotations(word: int, n_bits: int) -> list[int]:
    return [rotate_word(word, k, n_bits) for k in range(n_bits)]


@functools.lru_cache(maxsize=8)
def code_table(n_bits: int = CODE_BITS, min_distance: int = MIN_DISTANCE) -> tuple[int, ...]:
    """Valid codewords, indexed by marker ID (see the module docstring).

    ``forbidden[w]`` marks every word within ``min_distance - 1`` of some
    rotation of an accepted codeword; the set is closed under rotation, so a
    candidate is acceptable iff it is not forbidden and far from its own
    rotations.
    """
    if not 4 <= n_bits <= 20:
        raise ValueError(f"n_bits must be in 4..20, got {n_bits}")
    if min_distance < 1:
        raise ValueError(f"min_distance must be >= 1, got {min_distance}")
    size = 1 << n_bits
    words = np.arange(size, dtype=np.int64)
    popcount = np.zeros(size, dtype=np.int64)
    for bit in range(n_bits):
        popcount += (words >> bit) & 1
    near = words[popcount <= min_distance - 1]  # error patterns within the radius
    forbidden = np.zeros(size, dtype=bool)
    accepted: list[int] = []
    for word in range(size):
        if forbidden[word]:
            continue
        rots = _rotations(word, n_bits)
        if min(hamming(word, r) for r in rots[1:]) < min_distance:
            continue
        accepted.append(word)
        for r in rots:
            forbidden[r ^ near] = True
    return tuple(accepted)


def n_ids() -> int:
    """Number of valid marker IDs (IDs are 0 .. n_ids() - 1)."""
    return len(code_table())


def codeword(marker_id: int) -> int:
    """Codeword (integer, bit 0 = first bit read) of a marker ID."""
    table = code_table()
    if not isinstance(marker_id, (int, np.integer)) or not 0 <= marker_id < len(table):
        raise ValueError(f"marker_id must be an integer in 0..{len(table) - 1}, got {marker_id!r}")
    return table[int(marker_id)]


def code_bits(marker_id: int) -> np.ndarray:
    """Ring bits of a marker, shape (CODE_BITS,) bool, in reading order
    (index 0 at the start point, then counter-clockwise)."""
    word = codeword(marker_id)
    return np.array([(word >> k) & 1 for k in range(CODE_BITS)], dtype=bool)


def bits_to_word(bits) -> int:
    """Integer word of a sequence of bits in reading order (bit 0 first)."""
    bits = np.asarray(bits).astype(bool).ravel()
    return int(sum(int(b) << k for k, b in enumerate(bits)))


def min_rotation_distance(a: int, b: int, n_bits: int = CODE_BITS) -> int:
    """``min_k hamming(a, rot(b, k))``; for ``a == b`` only ``k != 0`` count."""
    ks = range(1, n_bits) if a == b else range(n_bits)
    return min(hamming(a, rotate_word(b, k, n_bits)) for k in ks)


@dataclass(frozen=True)
class CodeMatch:
    """Result of :func:`identify`.

    ``rotation``: the read word equals the codeword rotated by this many
    positions, i.e. the reading started ``rotation`` positions
    counter-clockwise of the true start. ``n_errors``: bits corrected.
    """

    marker_id: int
    rotation: int
    n_errors: int


def identify(word: int, *, max_errors: int = 1, any_rotation: bool = True) -> CodeMatch | None:
    """Marker ID of a word read from a ring, or None.

    Finds the codeword nearest to ``word`` over all rotations (only rotation
    0 if ``any_rotation`` is False). Returns it if at most ``max_errors``
    bits differ. With ``max_errors <= 1`` the answer is unique by
    construction (minimum distance 3 over rotations).
    """
    if not 0 <= max_errors <= (MIN_DISTANCE - 1) // 2:
        raise ValueError(f"max_errors must be in 0..{(MIN_DISTANCE - 1) // 2}, got {max_errors}")
    if not 0 <= word < (1 << CODE_BITS):
        raise ValueError(f"word must be in 0..{(1 << CODE_BITS) - 1}, got {word}")
    ks = range(CODE_BITS) if any_rotation else (0,)
    for marker_id, cw in enumerate(code_table()):
        for k in ks:
            d = hamming(word, rotate_word(cw, k))
            if d <= max_errors:
                return CodeMatch(marker_id=marker_id, rotation=k, n_errors=d)
    return None


def write_code_table(path: str | os.PathLike) -> Path:
    """Write the code table as CSV (id, word, bits b0..b13 in reading order,
    n_ring_dots), atomically."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["id", "word", "bits_ccw_from_start", "n_ring_dots"])
    for marker_id, word in enumerate(code_table()):
        bits = "".join(str((word >> k) & 1) for k in range(CODE_BITS))
        w.writerow([marker_id, word, bits, bits.count("1")])
    write_atomic(path, buf.getvalue().encode())
    return path


# ----------------------------------------------------------------------- geometry


@dataclass(frozen=True)
class MarkerGeometry:
    """Marker layout in units of the outer radius R (marker coordinates).

    Defaults: centre disc of radius 0.30 R; 14 ring dots of radius 0.08 R on
    a ring of radius 0.60 R (gap between neighbouring dots 0.11 R); the
    initial point, a dot of radius 0.08 R at 0.85 R on the ray of bit 0
    (gap to bit 0's dot 0.09 R). Everything lies within 0.93 R; the rest of
    the unit disc is quiet zone. A ring dot's diameter is 0.08 of the marker
    diameter.
    """

    centre_radius: float = 0.30
    ring_radius: float = 0.60
    dot_radius: float = 0.08
    start_radius: float = 0.85
    start_dot_radius: float = 0.08
    n_bits: int = CODE_BITS

    def __post_init__(self) -> None:
        for name in ("centre_radius", "ring_radius", "dot_radius", "start_radius", "start_dot_radius"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0.0):
                raise ValueError(f"MarkerGeometry.{name} must be positive, got {value}")
        if self.n_bits != CODE_BITS:
            raise ValueError(f"MarkerGeometry.n_bits must be {CODE_BITS} (the code table's), got {self.n_bits}")
        if self.centre_radius >= self.ring_radius - self.dot_radius:
            raise ValueError("MarkerGeometry.centre_radius: centre disc overlaps the ring dots")
        chord = 2.0 * self.ring_radius * np.sin(np.pi / self.n_bits)
        if 2.0 * self.dot_radius >= chord:
            raise ValueError("MarkerGeometry.dot_radius: neighbouring ring dots overlap")
        if self.start_radius - self.start_dot_radius <= self.ring_radius + self.dot_radius:
            raise ValueError("MarkerGeometry.start_radius: initial point overlaps the ring")
        if self.start_radius + self.start_dot_radius > 1.0:
            raise ValueError("MarkerGeometry.start_radius: initial point leaves the unit disc")


DEFAULT_GEOMETRY = MarkerGeometry()


def ring_points(geometry: MarkerGeometry = DEFAULT_GEOMETRY) -> np.ndarray:
    """Centres of the ring positions in marker coordinates, shape (n_bits, 2):
    row k = (x_m, y_m) of bit k (reading order, counter-clockwise from the
    top). Each dot has radius ``geometry.dot_radius``."""
    angles = np.pi / 2.0 + 2.0 * np.pi * np.arange(geometry.n_bits) / geometry.n_bits
    return geometry.ring_radius * np.column_stack([np.cos(angles), np.sin(angles)])


def start_point(geometry: MarkerGeometry = DEFAULT_GEOMETRY) -> np.ndarray:
    """Centre of the initial point in marker coordinates, shape (2,); its dot
    has radius ``geometry.start_dot_radius``."""
    return np.array([0.0, geometry.start_radius])


# -------------------------------------------------------------------------- image


def _paint_ellipse(canvas: np.ndarray, col: float, row: float, a_col: float, a_row: float, value: float) -> None:
    """Paint an axis-aligned filled ellipse, anti-aliased, into ``canvas``
    (float, (H, W)) in place: pixel (i, j) has its centre at (col j, row i);
    ``a_col``/``a_row`` are the semi-axes in pixels. Coverage is a one-pixel
    linear ramp across the edge (from the first-order distance to the
    edge), which is symmetric, so an image centroid is unbiased; a pixel
    keeps the larger of its old value and ``coverage * value``."""
    h, w = canvas.shape
    c0, c1 = max(int(np.floor(col - a_col - 1)), 0), min(int(np.ceil(col + a_col + 2)), w)
    r0, r1 = max(int(np.floor(row - a_row - 1)), 0), min(int(np.ceil(row + a_row + 2)), h)
    if c0 >= c1 or r0 >= r1:
        return
    dx = (np.arange(c0, c1) - col)[None, :]
    dy = (np.arange(r0, r1) - row)[:, None]
    rho = np.sqrt((dx / a_col) ** 2 + (dy / a_row) ** 2)
    grad = np.sqrt((dx / a_col**2) ** 2 + (dy / a_row**2) ** 2) / np.maximum(rho, 1e-12)
    # at the centre the gradient vanishes; take the smaller semi-axis' slope
    grad = np.where(rho < 1e-9, 1.0 / min(a_col, a_row), grad)
    dist_px = (rho - 1.0) / grad
    coverage = np.clip(0.5 - dist_px, 0.0, 1.0)
    block = canvas[r0:r1, c0:c1]
    np.maximum(block, coverage * value, out=block)


def paint_marker(
    canvas: np.ndarray,
    *,
    marker_id: int,
    centre_col: float,
    centre_row: float,
    radius_cols: float,
    radius_rows: float,
    geometry: MarkerGeometry = DEFAULT_GEOMETRY,
) -> None:
    """Paint one marker's marks (value 1.0) into a float canvas (H, W) in place.

    The canvas is an image of the marker's plane with rows growing *down* the
    printed page (towards -y_m) and columns to the right (+x_m); pixel centres
    at integer (col, row). ``radius_cols``/``radius_rows``: the outer radius R
    in pixels along columns/rows (different for a stretched marker or a
    texture with unequal pixel scales). Background is left untouched.
    """
    if radius_cols <= 0.0 or radius_rows <= 0.0:
        raise ValueError("paint_marker: radius_cols and radius_rows must be positive")
    bits = code_bits(marker_id)

    def paint(xy_m: np.ndarray, r: float) -> None:
        _paint_ellipse(
            canvas,
            centre_col + xy_m[0] * radius_cols,
            centre_row - xy_m[1] * radius_rows,
            r * radius_cols,
            r * radius_rows,
            1.0,
        )

    paint(np.zeros(2), geometry.centre_radius)
    for bit, xy in zip(bits, ring_points(geometry)):
        if bit:
            paint(xy, geometry.dot_radius)
    paint(start_point(geometry), geometry.start_dot_radius)


def marker_image(
    marker_id: int,
    *,
    size_px: int,
    stretch: float = 1.0,
    geometry: MarkerGeometry = DEFAULT_GEOMETRY,
) -> np.ndarray:
    """Image of one marker, white (255) marks on black (0), uint8.

    ``size_px``: width in pixels (= the marker's outer diameter). ``stretch``:
    height / width of the marker (its along-track stretch, >= 1 for the
    landing target), so the image is ``(round(size_px * stretch), size_px)``.
    Up in the image is +y_m (+x_W on a target).
    """
    if not isinstance(size_px, (int, np.integer)) or size_px < 8:
        raise ValueError(f"size_px must be an integer >= 8, got {size_px!r}")
    if not (np.isfinite(stretch) and stretch > 0.0):
        raise ValueError(f"stretch must be positive, got {stretch}")
    width = int(size_px)
    height = int(round(size_px * stretch))
    canvas = np.zeros((height, width), dtype=np.float64)
    paint_marker(
        canvas,
        marker_id=marker_id,
        centre_col=(width - 1) / 2.0,
        centre_row=(height - 1) / 2.0,
        radius_cols=width / 2.0,
        radius_rows=height / 2.0,
        geometry=geometry,
    )
    return np.round(canvas * 255.0).astype(np.uint8)
