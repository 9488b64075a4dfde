"""The coded marker: code-table properties, identification, geometry, images."""

import csv

import numpy as np
import pytest

from landsim.target import markers
from landsim.paths import targets_dir

TABLE = markers.code_table()
N = markers.CODE_BITS


def test_table_size_and_determinism():
    assert N == 14
    assert len(TABLE) == 41
    assert markers.code_table.__wrapped__() == TABLE  # recomputed from scratch
    assert TABLE[:5] == (11, 29, 83, 103, 191)
    assert all(0 < w < 2**N for w in TABLE)


def test_each_word_is_the_smallest_of_its_rotation_class_and_classes_are_distinct():
    classes = set()
    for w in TABLE:
        rots = {markers.rotate_word(w, k) for k in range(N)}
        assert w == min(rots)
        assert w & 1  # hence a dot always sits next to the initial point
        classes.add(frozenset(rots))
    assert len(classes) == len(TABLE)


def test_min_hamming_distance_over_rotations_is_3():
    d_self = [markers.min_rotation_distance(a, a) for a in TABLE]
    d_pair = [markers.min_rotation_distance(a, b) for i, a in enumerate(TABLE) for b in TABLE[i + 1:]]
    assert min(d_self) >= 3
    assert min(d_pair) == 3  # >= 3 guaranteed, and the greedy scan is tight
    # rotations commute with the distance: check the other order too
    assert all(
        markers.min_rotation_distance(b, a) >= 3 for i, a in enumerate(TABLE) for b in TABLE[i + 1:]
    )


def test_single_bit_flip_or_rotation_never_gives_another_valid_id():
    all_rotations = {markers.rotate_word(w, k): i for i, w in enumerate(TABLE) for k in range(N)}
    for marker_id, w in enumerate(TABLE):
        for k in range(N):
            rotated = markers.rotate_word(w, k)
            assert all_rotations[rotated] == marker_id
            match = markers.identify(rotated)
            assert (match.marker_id, match.rotation, match.n_errors) == (marker_id, k, 0)
            for bit in range(N):
                flipped = rotated ^ (1 << bit)
                assert all_rotations.get(flipped, marker_id) == marker_id
                match = markers.identify(flipped)
                assert (match.marker_id, match.rotation, match.n_errors) == (marker_id, k, 1)


def test_identify_without_rotation_and_without_correction():
    w = TABLE[7]
    assert markers.identify(markers.rotate_word(w, 3), any_rotation=False) is None
    assert markers.identify(w ^ 0b100, max_errors=0) is None
    assert markers.identify(w, max_errors=0, any_rotation=False).marker_id == 7
    with pytest.raises(ValueError, match="max_errors"):
        markers.identify(w, max_errors=2)
    with pytest.raises(ValueError, match="word"):
        markers.identify(2**N)


def test_bits_round_trip_and_bad_ids():
    for marker_id in (0, 10, 40):
        bits = markers.code_bits(marker_id)
        assert bits.shape == (N,) and bits.dtype == bool
        assert markers.bits_to_word(bits) == TABLE[marker_id]
    for bad in (-1, 41, 2.0, "3"):
        with pytest.raises(ValueError, match="marker_id"):
            markers.codeword(bad)


def test_committed_code_table_matches_the_code():
    with open(targets_dir() / "code_table_14bit.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [int(r["id"]) for r in rows] == list(range(len(TABLE)))
    assert [int(r["word"]) for r in rows] == list(TABLE)
    for r in rows:
        assert markers.bits_to_word([int(c) for c in r["bits_ccw_from_start"]]) == int(r["word"])
        assert int(r["n_ring_dots"]) == r["bits_ccw_from_start"].count("1")


def test_ring_geometry():
    g = markers.DEFAULT_GEOMETRY
    pts = markers.ring_points(g)
    assert pts.shape == (N, 2)
    np.testing.assert_allclose(np.hypot(pts[:, 0], pts[:, 1]), g.ring_radius)
    np.testing.assert_allclose(pts[0], [0.0, g.ring_radius], atol=1e-12)  # bit 0 at the top
    # counter-clockwise: bit 1 is left of bit 0 (x_m right, y_m up)
    assert pts[1, 0] < 0.0
    np.testing.assert_allclose(markers.start_point(g), [0.0, g.start_radius])
    # bit 0 is the ring position nearest to the initial point
    assert np.argmin(np.linalg.norm(pts - markers.start_point(g), axis=1)) == 0
    gaps = np.linalg.norm(pts - np.roll(pts, 1, axis=0), axis=1) - 2 * g.dot_radius
    assert gaps.min() > 0.1


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(dot_radius=0.14), "dot_radius"),
        (dict(centre_radius=0.55), "centre_radius"),
        (dict(start_radius=0.7), "start_radius"),
        (dict(start_radius=0.95), "start_radius"),
        (dict(ring_radius=-1.0), "ring_radius"),
        (dict(n_bits=12), "n_bits"),
    ],
)
def test_geometry_validation(kwargs, field):
    with pytest.raises(ValueError, match=field):
        markers.MarkerGeometry(**kwargs)


def _expected_white_fraction(marker_id: int, g: markers.MarkerGeometry) -> float:
    n_dots = int(markers.code_bits(marker_id).sum())
    area = np.pi * (g.centre_radius**2 + n_dots * g.dot_radius**2 + g.start_dot_radius**2)
    return area / 4.0  # image spans the square [-1, 1]^2


@pytest.mark.parametrize("size_px, tol", [(64, 0.03), (600, 0.003)])
def test_marker_image_at_two_resolutions(size_px, tol):
    g = markers.DEFAULT_GEOMETRY
    marker_id = 13
    img = markers.marker_image(marker_id, size_px=size_px)
    assert img.shape == (size_px, size_px) and img.dtype == np.uint8
    assert img.min() == 0 and img.max() == 255
    # anti-aliased: intermediate grey levels on the edges
    assert np.count_nonzero((img > 0) & (img < 255)) > 0
    white = img.astype(float).mean() / 255.0
    assert white == pytest.approx(_expected_white_fraction(marker_id, g), rel=tol)

    def sample(xy):  # marker coordinates -> pixel value
        c = (size_px - 1) / 2 + xy[0] * size_px / 2
        r = (size_px - 1) / 2 - xy[1] * size_px / 2
        return img[int(round(r)), int(round(c))]

    assert sample((0.0, 0.0)) == 255
    assert sample(markers.start_point(g)) == 255
    read = [sample(p) > 127 for p in markers.ring_points(g)]
    assert read == list(markers.code_bits(marker_id))
    assert sample((0.0, 0.45)) == 0  # between centre disc and ring


def test_stretched_marker_image():
    img = markers.marker_image(2, size_px=80, stretch=3.0)
    assert img.shape == (240, 80)
    # the centre disc is an ellipse 3x taller than wide
    col = img[:, 40] > 127
    row = img[120, :] > 127
    centre_rows = np.count_nonzero(col[120 - 54:120 + 54])  # within 0.45 R of the centre
    centre_cols = np.count_nonzero(row[40 - 18:40 + 18])
    assert centre_rows / centre_cols == pytest.approx(3.0, rel=0.1)
    with pytest.raises(ValueError, match="size_px"):
        markers.marker_image(2, size_px=4)
    with pytest.raises(ValueError, match="stretch"):
        markers.marker_image(2, size_px=64, stretch=0.0)


# --------------------------------------------------------------- targets (TOML)

import copy  # noqa: E402
import tomllib  # noqa: E402

from PIL import Image  # noqa: E402

from landsim import target as tgt  # noqa: E402

PAPER_TABLE_1 = {5: (40, 110), 7: (180, 110), 10: (110, 180), 13: (40, 250), 15: (180, 250)}


def test_paper_target_has_table_1():
    paper = tgt.load_target("paper")
    assert len(paper.markers) == 20
    assert sorted(paper.marker_ids) == list(range(1, 21))
    for marker_id, (x_mm, y_mm) in PAPER_TABLE_1.items():
        m = paper.marker(marker_id)
        assert (m.x_m, m.y_m) == pytest.approx((x_mm / 1000, y_mm / 1000))
    assert paper.stretch_x == 1.0 and paper.marker_radius_m == pytest.approx(0.028)
    np.testing.assert_allclose(paper.centre_W_m, [0.145, 0.18, 0.0])


def test_landing_target_is_planar_and_fits_the_runway():
    landing = tgt.load_target("landing")
    assert len(landing.markers) >= 8
    assert set(landing.marker_ids).isdisjoint(tgt.load_target("paper").marker_ids)
    np.testing.assert_allclose(landing.centre_W_m, 0.0)  # the aim point is the W origin
    assert np.all(landing.marker_centres_W_m[:, 2] == 0.0)
    assert np.all(landing.outline_W_m[:, 2] == 0.0)
    assert landing.board_y_max_m - landing.board_y_min_m < 12.0  # runway width
    ring = landing.ring_points_W_m(landing.marker_ids[0])
    assert ring.shape == (N, 3) and np.all(ring[:, 2] == 0.0)
    # stretched along x: bit 0 (top of the printed marker) lies at +x
    m = landing.markers[0]
    top = landing.marker_to_W(m.marker_id, np.array([[0.0, 1.0]]))[0]
    np.testing.assert_allclose(top, [m.x_m + landing.stretch_x * landing.marker_radius_m, m.y_m, 0.0])


def _paper_dict():
    with open(targets_dir() / "paper.toml", "rb") as f:
        return tomllib.load(f)


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda d: d["marker"][0].update(id=99), "id must be an integer in 0..40"),
        (lambda d: d["marker"][1].update(id=1), "id is used twice"),
        (lambda d: d["marker"][0].update(x_mm=5.0), "does not fit on the board"),
        (lambda d: d["marker"][0].update(x_mm=60.0, y_mm=60.0), "overlap"),
        (lambda d: d["markers"].update(diameter_mm=-1.0), "marker_radius_m must be positive"),
        (lambda d: d["markers"].update(stretch_x=0.5), "stretch_x"),
        (lambda d: d["markers"].update(colour="red"), r"unknown key\(s\) \['colour'\]"),
        (lambda d: d["board"].update(background_rgb=[0, 0, 300]), "background_rgb"),
        (lambda d: d["board"].pop("x_max_mm"), "missing x_max_mm"),
        (lambda d: d["board"].update(x_min_mm=400.0), "board_x_min_m must be < board_x_max_m"),
        (lambda d: d["sheet"].update(dpi=20), "dpi"),
        (lambda d: d["marker"][0].update(y_mm="110"), "y_mm must be a finite number"),
        (lambda d: d.pop("marker"), r"\[\[marker\]\]"),
        (lambda d: d.update(colour=1), "unknown top-level key"),
    ],
)
def test_target_validation_names_the_field(edit, message):
    data = copy.deepcopy(_paper_dict())
    edit(data)
    with pytest.raises(ValueError, match=message):
        tgt.target_from_dict(data, source="test.toml")


def test_unknown_target_name():
    with pytest.raises(ValueError, match="built-in: landing, paper"):
        tgt.load_target("moon")


def test_board_image_pixel_convention():
    paper = tgt.load_target("paper")
    px_per_m = 2000.0  # 2 px/mm: 720 x 580 px
    img = tgt.board_image(paper, px_per_m=px_per_m)
    assert img.shape == (580, 720, 3) and img.dtype == np.uint8
    g = paper.geometry
    for marker_id in (5, 13, 20):
        bits = markers.code_bits(marker_id)
        pts = paper.marker_to_W(marker_id, np.vstack([[0.0, 0.0], markers.start_point(g), markers.ring_points(g)]))
        cols = (pts[:, 1] - paper.board_y_min_m) * px_per_m - 0.5
        rows = (paper.board_x_max_m - pts[:, 0]) * px_per_m - 0.5
        values = img[np.round(rows).astype(int), np.round(cols).astype(int), 0]
        assert values[0] == 255 and values[1] == 255
        assert list(values[2:] > 127) == list(bits)
    # unequal scales: a stretched layout keeps its proportions in metres
    landing = tgt.load_target("landing")
    tex = tgt.board_image(landing, px_per_m=50.0, px_per_m_x=10.0)
    assert tex.shape == (310, 440, 3)


@pytest.mark.parametrize("name, suffix", [("landing", ".png"), ("landing", ".pdf"), ("paper", ".png")])
def test_write_sheet(tmp_path, name, suffix):
    out = tgt.write_sheet(name, tmp_path / f"sheet{suffix}", dpi=100 if name == "paper" else None)
    assert out.exists() and not list(tmp_path.glob(".*"))  # no temporary left behind
    if suffix == ".png":
        with Image.open(out) as im:
            target = tgt.load_target(name)
            spec = target.sheet
            dpi = 100 if name == "paper" else spec.dpi
            board_w_px = round(target.board_size_m[1] * dpi / 0.0254 * spec.scale)
            assert im.info["dpi"][0] == pytest.approx(dpi, abs=0.01)
            assert board_w_px < im.width < board_w_px + dpi / 25.4 * 60
    else:
        assert out.read_bytes()[:5] == b"%PDF-"
    with pytest.raises(ValueError, match=".png or .pdf"):
        tgt.write_sheet(name, tmp_path / "sheet.jpg")
