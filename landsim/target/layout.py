"""Coded targets: load their TOML definitions, draw their boards, print sheets.

A target is a flat board lying on the target plane z_W = 0 carrying coded
markers (:mod:`landsim.target.markers`) at known positions. Definitions live in
``targets/<name>.toml`` (see ``targets/README.md`` for the schema); lengths in
the files are millimetres (keys end in ``_mm``), in the code metres.

Orientation on the ground: the printed board's "up" points along +x_W (away
from an approaching aircraft), its "right" along +y_W; the board is seen from
above (from -z_W). A marker with centre ``(X, Y)``, outer radius ``R`` (across
track, along y) and along-track stretch ``s`` maps marker coordinates
``(x_m, y_m)`` (units of R) to ``p_W = (X + s R y_m, Y + R x_m, 0)``: a
stretched marker is an ellipse on the ground, longer along x, so that seen
along a shallow glide path its image is near-round.

Board texture pixel convention: row 0 is the far edge (x_max), column 0 the
left edge (y_min); pixel (row i, col j) covers
``x in [x_max - (i+1)/sx, x_max - i/sx]``, ``y in [y_min + j/sy, y_min + (j+1)/sy]``
for scales ``sx``, ``sy`` in px/m.
"""

from __future__ import annotations

import math
import os
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

from landsim.fileio import atomic_path
from landsim.paths import targets_dir
from landsim.target import markers

__all__ = [
    "MarkerPlacement",
    "SheetSpec",
    "Target",
    "builtin_target_names",
    "load_target",
    "target_from_dict",
    "board_image",
    "write_sheet",
]

_MM = 1e-3
_INCH_M = 0.0254


@dataclass(frozen=True)
class MarkerPlacement:
    """One marker on the board: its ID and centre on the plane z_W = 0 [m]."""

    marker_id: int
    x_m: float
    y_m: float

    @property
    def centre_W_m(self) -> np.ndarray:
        return np.array([self.x_m, self.y_m, 0.0])


@dataclass(frozen=True)
class SheetSpec:
    """How the printable sheet is drawn: ``scale`` = printed length / true
    length (1.0 = full size, 0.01 = 1:100) at ``dpi`` dots per inch."""

    scale: float = 1.0
    dpi: int = 300

    def __post_init__(self) -> None:
        if not (math.isfinite(self.scale) and 0.0 < self.scale <= 1.0):
            raise ValueError(f"sheet.scale must be in (0, 1], got {self.scale!r}")
        if not isinstance(self.dpi, int) or not 50 <= self.dpi <= 1200:
            raise ValueError(f"sheet.dpi must be an integer in 50..1200, got {self.dpi!r}")

    @property
    def px_per_m(self) -> float:
        """Sheet pixels per true metre on the ground."""
        return self.dpi / _INCH_M * self.scale


@dataclass(frozen=True)
class Target:
    """A coded target board on the plane z_W = 0 (lengths in metres, W frame).

    ``marker_radius_m``: outer radius R of every marker across track (along
    y); along track (x) it is ``stretch_x * R``. The board is the rectangle
    ``[board_x_min_m, board_x_max_m] x [board_y_min_m, board_y_max_m]``.
    Colours are 8-bit sRGB.
    """

    name: str
    description: str
    markers: tuple[MarkerPlacement, ...]
    marker_radius_m: float
    stretch_x: float
    board_x_min_m: float
    board_x_max_m: float
    board_y_min_m: float
    board_y_max_m: float
    foreground_rgb: tuple[int, int, int] = (255, 255, 255)
    background_rgb: tuple[int, int, int] = (0, 0, 0)
    sheet: SheetSpec = SheetSpec()
    texture_px_per_m: float | None = None
    texture_px_per_m_x: float | None = None
    geometry: markers.MarkerGeometry = markers.DEFAULT_GEOMETRY

    def __post_init__(self) -> None:
        _validate_target(self)

    # -- geometry -------------------------------------------------------------

    @property
    def board_size_m(self) -> tuple[float, float]:
        """(length along x, width along y) [m]."""
        return (self.board_x_max_m - self.board_x_min_m, self.board_y_max_m - self.board_y_min_m)

    @property
    def centre_W_m(self) -> np.ndarray:
        """Centre of the board [m, W], (3,): where the gimbal aims."""
        return np.array(
            [(self.board_x_min_m + self.board_x_max_m) / 2, (self.board_y_min_m + self.board_y_max_m) / 2, 0.0]
        )

    @property
    def outline_W_m(self) -> np.ndarray:
        """Board corners [m, W], (4, 3), counter-clockwise seen from above."""
        x0, x1, y0, y1 = self.board_x_min_m, self.board_x_max_m, self.board_y_min_m, self.board_y_max_m
        return np.array([[x0, y0, 0.0], [x0, y1, 0.0], [x1, y1, 0.0], [x1, y0, 0.0]])

    @property
    def marker_ids(self) -> tuple[int, ...]:
        return tuple(m.marker_id for m in self.markers)

    @property
    def marker_centres_W_m(self) -> np.ndarray:
        """Marker centres [m, W], (N, 3), in the order of :attr:`markers`."""
        return np.array([m.centre_W_m for m in self.markers]).reshape(-1, 3)

    def marker(self, marker_id: int) -> MarkerPlacement:
        for m in self.markers:
            if m.marker_id == marker_id:
                return m
        raise ValueError(f"target {self.name!r} has no marker with id {marker_id}")

    def marker_to_W(self, marker_id: int, xy_m: np.ndarray) -> np.ndarray:
        """Marker coordinates (N, 2) (units of R, x_m right, y_m up as
        printed) of one marker to W [m], (N, 3)."""
        m = self.marker(marker_id)
        xy = np.atleast_2d(np.asarray(xy_m, dtype=float))
        R = self.marker_radius_m
        return np.column_stack(
            [m.x_m + self.stretch_x * R * xy[:, 1], m.y_m + R * xy[:, 0], np.zeros(len(xy))]
        )

    def marker_ellipse_W_m(self, marker_id: int, *, radius: float, n_points: int = 64) -> np.ndarray:
        """Points (n_points, 3) [m, W] on the boundary of a disc of ``radius``
        (units of R) centred on the marker, e.g. ``geometry.centre_radius``
        for the centre disc (an ellipse on the ground if stretched)."""
        t = np.linspace(0.0, 2.0 * np.pi, n_points, endpoint=False)
        return self.marker_to_W(marker_id, radius * np.column_stack([np.cos(t), np.sin(t)]))

    def ring_points_W_m(self, marker_id: int) -> np.ndarray:
        """Ring-position centres (CODE_BITS, 3) [m, W] of a marker, in reading order."""
        return self.marker_to_W(marker_id, markers.ring_points(self.geometry))

    def start_point_W_m(self, marker_id: int) -> np.ndarray:
        """Initial-point centre (3,) [m, W] of a marker."""
        return self.marker_to_W(marker_id, markers.start_point(self.geometry))[0]

    def default_texture_px_per_m(self) -> tuple[float, float]:
        """(across-track px/m along y, along-track px/m along x) for the
        renderer's texture: from the file, else the largest uniform scale
        whose long side is 4096 px."""
        length, width = self.board_size_m
        across = self.texture_px_per_m or 4096.0 / max(length, width)
        along = self.texture_px_per_m_x or across
        return float(across), float(along)


def _fail(where: str, message: str) -> None:
    raise ValueError(f"{where}: {message}")


def _validate_target(t: Target) -> None:
    where = f"target {t.name!r}"
    if not t.name or not isinstance(t.name, str):
        _fail("target", "name must be a non-empty string")
    for field_name in ("marker_radius_m", "stretch_x"):
        value = getattr(t, field_name)
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            _fail(where, f"{field_name} must be positive, got {value!r}")
    if t.stretch_x < 1.0:
        _fail(where, f"stretch_x must be >= 1 (markers are stretched along x only), got {t.stretch_x}")
    for lo, hi in (("board_x_min_m", "board_x_max_m"), ("board_y_min_m", "board_y_max_m")):
        a, b = getattr(t, lo), getattr(t, hi)
        if not (math.isfinite(a) and math.isfinite(b) and a < b):
            _fail(where, f"{lo} must be < {hi}, got {a} and {b}")
    for field_name in ("foreground_rgb", "background_rgb"):
        rgb = getattr(t, field_name)
        if len(rgb) != 3 or not all(isinstance(c, int) and 0 <= c <= 255 for c in rgb):
            _fail(where, f"{field_name} must be three integers in 0..255, got {rgb!r}")
    for field_name in ("texture_px_per_m", "texture_px_per_m_x"):
        value = getattr(t, field_name)
        if value is not None and not (math.isfinite(value) and value > 0):
            _fail(where, f"{field_name} must be positive, got {value!r}")
    if t.texture_px_per_m_x is not None and t.texture_px_per_m is None:
        _fail(where, "texture_px_per_m_x needs texture_px_per_m")
    if t.texture_px_per_m is not None:
        across, along = t.texture_px_per_m, t.texture_px_per_m_x or t.texture_px_per_m
        length, width = t.board_size_m
        if max(length * along, width * across) > 8192:
            _fail(where, "texture_px_per_m(_x) give a texture side > 8192 px")
    if not t.markers:
        _fail(where, "needs at least one marker")
    seen: set[int] = set()
    R, s = t.marker_radius_m, t.stretch_x
    n = markers.n_ids()
    for k, m in enumerate(t.markers):
        w = f"{where} marker[{k}] (id {m.marker_id})"
        if not isinstance(m.marker_id, int) or not 0 <= m.marker_id < n:
            _fail(w, f"id must be an integer in 0..{n - 1}")
        if m.marker_id in seen:
            _fail(w, "id is used twice")
        seen.add(m.marker_id)
        if not (t.board_x_min_m <= m.x_m - s * R and m.x_m + s * R <= t.board_x_max_m
                and t.board_y_min_m <= m.y_m - R and m.y_m + R <= t.board_y_max_m):
            _fail(w, f"marker at x={m.x_m} m, y={m.y_m} m does not fit on the board")
    centres = np.array([[m.x_m / s, m.y_m] for m in t.markers]) / R
    if len(centres) > 1:
        d = np.linalg.norm(centres[:, None, :] - centres[None, :, :], axis=-1)
        np.fill_diagonal(d, np.inf)
        i, j = np.unravel_index(np.argmin(d), d.shape)
        if d[i, j] < 2.0:
            _fail(where, f"markers id {t.markers[i].marker_id} and id {t.markers[j].marker_id} overlap")


# ------------------------------------------------------------------------ loading

_TOP_KEYS = {"name", "description", "board", "markers", "marker", "sheet", "texture"}
_BOARD_KEYS = {"x_min_mm", "x_max_mm", "y_min_mm", "y_max_mm", "background_rgb"}
_MARKERS_KEYS = {"diameter_mm", "stretch_x", "foreground_rgb"}
_MARKER_KEYS = {"id", "x_mm", "y_mm"}
_SHEET_KEYS = {"scale", "dpi"}
_TEXTURE_KEYS = {"px_per_m", "px_per_m_x"}


def _table(data: dict, key: str, allowed: set[str], where: str, required: bool = True) -> dict:
    if key not in data:
        if required:
            _fail(where, f"missing table [{key}]")
        return {}
    value = data[key]
    if not isinstance(value, dict):
        _fail(where, f"[{key}] must be a table")
    unknown = set(value) - allowed
    if unknown:
        _fail(where, f"[{key}] has unknown key(s) {sorted(unknown)}; allowed: {sorted(allowed)}")
    return value


def _number(table: dict, key: str, where: str, default=None) -> float:
    if key not in table:
        if default is None:
            _fail(where, f"missing {key}")
        return default
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        _fail(where, f"{key} must be a finite number, got {value!r}")
    return float(value)


def _rgb(table: dict, key: str, where: str, default: tuple[int, int, int]) -> tuple[int, int, int]:
    value = table.get(key, list(default))
    if not isinstance(value, list) or len(value) != 3 or not all(
        isinstance(c, int) and not isinstance(c, bool) and 0 <= c <= 255 for c in value
    ):
        _fail(where, f"{key} must be a list of three integers in 0..255, got {value!r}")
    return tuple(value)


def target_from_dict(data: dict, *, source: str = "<dict>") -> Target:
    """Build and validate a :class:`Target` from parsed TOML (mm in the file)."""
    where = f"target file {source}"
    if not isinstance(data, dict):
        _fail(where, "must be a TOML table")
    unknown = set(data) - _TOP_KEYS
    if unknown:
        _fail(where, f"unknown top-level key(s) {sorted(unknown)}; allowed: {sorted(_TOP_KEYS)}")
    name = data.get("name")
    if not isinstance(name, str) or not name:
        _fail(where, "name must be a non-empty string")
    description = data.get("description", "")
    if not isinstance(description, str):
        _fail(where, "description must be a string")
    board = _table(data, "board", _BOARD_KEYS, where)
    mk = _table(data, "markers", _MARKERS_KEYS, where)
    sheet = _table(data, "sheet", _SHEET_KEYS, where, required=False)
    texture = _table(data, "texture", _TEXTURE_KEYS, where, required=False)
    entries = data.get("marker")
    if not isinstance(entries, list) or not entries:
        _fail(where, "needs at least one [[marker]] entry")
    placements = []
    for k, entry in enumerate(entries):
        w = f"{where} [[marker]] #{k}"
        if not isinstance(entry, dict):
            _fail(w, "must be a table")
        unknown = set(entry) - _MARKER_KEYS
        if unknown:
            _fail(w, f"unknown key(s) {sorted(unknown)}; allowed: {sorted(_MARKER_KEYS)}")
        marker_id = entry.get("id")
        if isinstance(marker_id, bool) or not isinstance(marker_id, int):
            _fail(w, f"id must be an integer, got {marker_id!r}")
        placements.append(
            MarkerPlacement(
                marker_id=marker_id,
                x_m=_number(entry, "x_mm", w) * _MM,
                y_m=_number(entry, "y_mm", w) * _MM,
            )
        )
    dpi = sheet.get("dpi", 300)
    if isinstance(dpi, bool) or not isinstance(dpi, int):
        _fail(where, f"[sheet] dpi must be an integer, got {dpi!r}")
    try:
        sheet_spec = SheetSpec(scale=_number(sheet, "scale", where, default=1.0), dpi=dpi)
        px_per_m = _number(texture, "px_per_m", where, default=0.0) or None
        px_per_m_x = _number(texture, "px_per_m_x", where, default=0.0) or None
        return Target(
            name=name,
            description=description,
            markers=tuple(placements),
            marker_radius_m=_number(mk, "diameter_mm", f"{where} [markers]") * _MM / 2.0,
            stretch_x=_number(mk, "stretch_x", f"{where} [markers]", default=1.0),
            board_x_min_m=_number(board, "x_min_mm", f"{where} [board]") * _MM,
            board_x_max_m=_number(board, "x_max_mm", f"{where} [board]") * _MM,
            board_y_min_m=_number(board, "y_min_mm", f"{where} [board]") * _MM,
            board_y_max_m=_number(board, "y_max_mm", f"{where} [board]") * _MM,
            foreground_rgb=_rgb(mk, "foreground_rgb", f"{where} [markers]", (255, 255, 255)),
            background_rgb=_rgb(board, "background_rgb", f"{where} [board]", (0, 0, 0)),
            sheet=sheet_spec,
            texture_px_per_m=px_per_m,
            texture_px_per_m_x=px_per_m_x,
        )
    except ValueError as err:
        if str(err).startswith(where):
            raise
        raise ValueError(f"{where}: {err}") from None


def builtin_target_names() -> tuple[str, ...]:
    """Names of the targets shipped in ``targets/`` (``<name>.toml``)."""
    return tuple(sorted(p.stem for p in targets_dir().glob("*.toml")))


def load_target(name_or_path: str | os.PathLike) -> Target:
    """Load a built-in target by name ("paper", "landing") or a ``.toml``
    file by path."""
    candidate = Path(name_or_path)
    if candidate.suffix == ".toml":
        path = candidate
    else:
        path = targets_dir() / f"{name_or_path}.toml"
        if not path.is_file():
            raise ValueError(f"unknown target {str(name_or_path)!r}; built-in: {', '.join(builtin_target_names())}")
    if path.is_dir():
        raise ValueError(f"target file {path} is a folder: give the path of a target .toml file")
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except FileNotFoundError:
        raise ValueError(f"target file {path} does not exist") from None
    except tomllib.TOMLDecodeError as err:
        raise ValueError(f"target file {path}: invalid TOML: {err}") from None
    except UnicodeDecodeError:
        raise ValueError(f"target file {path} is not a text (UTF-8 TOML) file") from None
    except OSError as err:
        raise ValueError(f"cannot read target file {path}: {err.strerror or err}") from None
    return target_from_dict(data, source=str(path))


# ------------------------------------------------------------------------ drawing


def board_image(target: Target, *, px_per_m: float, px_per_m_x: float | None = None) -> np.ndarray:
    """The whole board as an RGB image, (H, W, 3) uint8, anti-aliased.

    ``px_per_m``: pixels per metre across track (columns, along y);
    ``px_per_m_x``: along track (rows, along x), default the same. Size is
    ``H = round(length * px_per_m_x)``, ``W = round(width * px_per_m)``, and
    the exact scales ``H / length``, ``W / width`` are used for drawing, so the
    image spans the board exactly (see the module docstring for the pixel
    convention).
    """
    if not (math.isfinite(px_per_m) and px_per_m > 0):
        raise ValueError(f"px_per_m must be positive, got {px_per_m!r}")
    px_per_m_x = px_per_m if px_per_m_x is None else px_per_m_x
    if not (math.isfinite(px_per_m_x) and px_per_m_x > 0):
        raise ValueError(f"px_per_m_x must be positive, got {px_per_m_x!r}")
    length, width = target.board_size_m
    height_px, width_px = max(int(round(length * px_per_m_x)), 1), max(int(round(width * px_per_m)), 1)
    if height_px * width_px > 16384 * 16384:
        raise ValueError(f"board image of {width_px} x {height_px} px is too large")
    sx, sy = height_px / length, width_px / width
    canvas = np.zeros((height_px, width_px), dtype=np.float32)
    R = target.marker_radius_m
    for m in target.markers:
        markers.paint_marker(
            canvas,
            marker_id=m.marker_id,
            centre_col=(m.y_m - target.board_y_min_m) * sy - 0.5,
            centre_row=(target.board_x_max_m - m.x_m) * sx - 0.5,
            radius_cols=R * sy,
            radius_rows=target.stretch_x * R * sx,
            geometry=target.geometry,
        )
    bg = np.array(target.background_rgb, dtype=np.float32)
    fg = np.array(target.foreground_rgb, dtype=np.float32)
    out = np.empty((height_px, width_px, 3), dtype=np.uint8)
    for c in range(3):
        out[..., c] = np.round(bg[c] + canvas * (fg[c] - bg[c])).astype(np.uint8)
    return out


def _atomic_save(image, path: Path, **save_kwargs) -> None:
    with atomic_path(path) as tmp:
        image.save(tmp, **save_kwargs)


def write_sheet(
    name: str | os.PathLike,
    out_path: str | os.PathLike,
    *,
    scale: float | None = None,
    dpi: int | None = None,
) -> Path:
    """Write a printable sheet of a target to ``out_path`` (``.png`` or ``.pdf``).

    The board is drawn at ``scale`` (printed length / true length) and ``dpi``
    (defaults from the target's [sheet] table: 1:1 at 300 dpi for ``paper``,
    1:125 for ``landing``), with a 3 mm white margin, a scale bar and a
    caption beside (landscape board) or below (portrait board) it. The PNG carries its dpi; the PDF page
    has the true printed size. Written atomically (temporary file in the
    same folder, then ``os.replace``). Returns the path written.
    """
    from PIL import Image, ImageDraw, ImageFont

    target = load_target(name)
    spec = SheetSpec(
        scale=target.sheet.scale if scale is None else float(scale),
        dpi=target.sheet.dpi if dpi is None else dpi,
    )
    out = Path(out_path)
    if out.is_dir():
        raise ValueError(f"out_path {str(out)!r} is a folder: give a file name ending in .png or .pdf")
    fmt = {".png": "PNG", ".pdf": "PDF"}.get(out.suffix.lower())
    if fmt is None:
        raise ValueError(f"out_path must end in .png or .pdf, got {str(out)!r}")
    if not out.parent.is_dir():
        raise ValueError(f"folder {out.parent} does not exist")
    px_per_m = spec.px_per_m
    board = Image.fromarray(board_image(target, px_per_m=px_per_m))
    px_per_mm_printed = spec.dpi / 25.4

    def px(mm: float) -> int:
        return int(round(mm * px_per_mm_printed))

    try:
        font = ImageFont.load_default(size=max(px(2.5), 10))
    except TypeError:  # Pillow < 10.1
        font = ImageFont.load_default()
    length, width = target.board_size_m
    ratio = f"1:{1 / spec.scale:g}" if spec.scale < 1 else "1:1"
    text = (
        f"landsim target '{target.name}', scale {ratio} at {spec.dpi} dpi. True board size "
        f"{width * 1e3:.0f} mm across (y_W) x {length * 1e3:.0f} mm along (x_W). "
        f"Up = +x_W (landing direction), right = +y_W. Marker IDs {min(target.marker_ids)}-{max(target.marker_ids)}, "
        f"{markers.CODE_BITS}-bit ring code read counter-clockwise from the initial point."
    )
    # caption beside a landscape board, below a portrait one (keeps the
    # paper board at 1:1 within A3 landscape, the landing sheet within A4)
    margin = px(3.0)
    beside = board.width > board.height
    column_w = px(45.0) if beside else board.width
    measure = ImageDraw.Draw(Image.new("RGB", (1, 1)))
    lines: list[str] = []
    for word in text.split():
        if lines and measure.textlength(f"{lines[-1]} {word}", font=font) <= column_w:
            lines[-1] = f"{lines[-1]} {word}"
        else:
            lines.append(word)
    line_h, bar_h = px(3.5), px(6.0)
    caption_h = bar_h + line_h * len(lines)
    if beside:
        size = (board.width + column_w + 3 * margin, max(board.height, caption_h) + 2 * margin)
        x_cap, y_cap = board.width + 2 * margin, margin
    else:
        size = (board.width + 2 * margin, board.height + caption_h + 3 * margin)
        x_cap, y_cap = margin, board.height + 2 * margin
    page = Image.new("RGB", size, "white")
    page.paste(board, (margin, margin))
    draw = ImageDraw.Draw(page)
    bar_mm = 40.0 if column_w >= px(60.0) else 20.0
    draw.rectangle([x_cap, y_cap, x_cap + px(bar_mm), y_cap + px(1.5)], fill="black")
    draw.text((x_cap, y_cap + px(2.0)), f"{bar_mm:g} mm printed = {bar_mm / spec.scale:g} mm true", fill="black", font=font)
    for k, line in enumerate(lines):
        draw.text((x_cap, y_cap + bar_h + k * line_h), line, fill="black", font=font)
    if fmt == "PNG":
        _atomic_save(page, out, format=fmt, dpi=(spec.dpi, spec.dpi))
    else:
        _atomic_save(page, out, format=fmt, resolution=float(spec.dpi))
    return out
