"""The shipped model from Python equals `cargo xtask predict` on the same image, and robot
trajectories follow the quintic schedule."""

import json

import numpy as np
import pytest

import im2path
from conftest import REPO, read_png_gray, write_png_gray


def ring_image(size=120, centre=(70.0, 50.0), radii=(14.0, 20.0), dark_ink=False):
    """An upright elliptic ring (a zero) drawn with soft 2.5 px strokes."""
    y, x = np.mgrid[0:size, 0:size] + 0.5
    r = np.hypot((x - centre[0]) / radii[0], (y - centre[1]) / radii[1])
    ink = np.clip(1.5 - np.abs(r - 1.0) * radii[0] / 1.25, 0.0, 1.0)
    value = 0.1 + 0.8 * ink
    if dark_ink:
        value = 1.0 - value
    return np.round(value * 255).astype(np.uint8)


@pytest.fixture(scope="module")
def model():
    return im2path.Model.load()


def test_predict_equals_the_command_line_on_the_same_png(model, xtask, tmp_path):
    # Both run im2path::Predictor and write im2path::PathDocument: the same document to the
    # last bit, strokes, segments and raw parameters included.
    pixels = ring_image(dark_ink=True)
    write_png_gray(tmp_path / "ring.png", pixels)
    xtask("predict", str(tmp_path / "ring.png"), "--out", str(tmp_path / "out"))
    text = (tmp_path / "out" / "ring.path.json").read_text()
    doc = json.loads(text)
    reading = model.predict(pixels)
    assert doc["version"] == 4 and len(reading) == len(doc["digits"]) == 1
    p, digit = reading[0], doc["digits"][0]
    assert p.ink == "dark-ink" and digit["ink"] == "dark-ink"
    assert reading.document(str(tmp_path / "ring.png"), doc["model"]) == text
    assert len(p.strokes) == len(digit["strokes"]) >= 1
    np.testing.assert_array_equal(p.parameters, digit["parameters"])
    np.testing.assert_allclose(p.path, digit["path_px"], rtol=0, atol=0)
    assert reading.text == doc["text"] and p.label == digit["label"]


def test_the_ring_is_found_where_it_was_drawn_and_the_aldmp_is_in_image_pixels(model):
    reading = model.predict(ring_image(), points=300)
    assert len(reading) == 1, "one ring, one digit"
    p = reading[0]
    assert p.frame == "image" and p.ink == "light-strokes" and not p.doubtful and p.digit_logit > 0
    assert p.path.shape == (300, 2)
    x0, y0, x1, y1 = p.bbox
    assert abs((x0 + x1) / 2 - 70) < 3 and abs((y0 + y1) / 2 - 50) < 3
    # The path lies on the drawn ring (radii 14 and 20 about (70, 50)) to a few px.
    r = np.hypot((p.path[:, 0] - 70) / 14, (p.path[:, 1] - 50) / 20)
    assert np.median(np.abs(r - 1.0)) * 14 < 2.0
    y, _, _ = p.aldmp.integrate(np.linspace(0.0, 1.0, 300))
    np.testing.assert_allclose(y, p.path, atol=1e-6)
    assert p.time_dmp is None and model.head == "aldmp" and model.trained_on == "pen"


def test_a_large_image_is_searched_downscaled_and_its_path_is_in_its_own_pixels(model):
    # 720 × 720 is over the 640 × 480 pixels the search reads: the ring six times as large is
    # read at 554 px, and traced on its ring in the array's own pixels.
    reading = model.predict(ring_image(size=720, centre=(420.0, 300.0), radii=(84.0, 120.0)))
    assert len(reading) == 1
    p = reading[0]
    r = np.hypot((p.path[:, 0] - 420) / 84, (p.path[:, 1] - 300) / 120)
    assert np.median(np.abs(r - 1.0)) * 84 < 6 * 2.0
    with pytest.raises(im2path.Error, match="the search's most pixels must be 4096 to 4194304, got 100"):
        model.predict(ring_image(), max_pixels=100)


def test_snapping_puts_the_path_on_the_rings_centre_line_and_can_be_turned_off(model, xtask, tmp_path):
    # The ring's centre line is the ellipse itself (radii 14 and 20 about (70, 50)); the
    # radial error is scaled to the 14 px radius, about a distance in pixels.
    def error(p):
        r = np.hypot((p.path[:, 0] - 70) / 14, (p.path[:, 1] - 50) / 20)
        return np.abs(r - 1.0) * 14
    on, off = model.predict(ring_image(), points=300)[0], model.predict(ring_image(), points=300, snap=False)[0]
    assert on.snapped and not off.snapped and on.crop == off.crop
    assert np.max(error(on)) < 0.1, "snapped: every point within 0.1 px of the centre line"
    assert np.median(error(off)) > 2 * np.median(error(on)), "the network's own path lies further off"
    write_png_gray(tmp_path / "ring.png", ring_image())
    xtask("predict", str(tmp_path / "ring.png"), "--no-snap", "--out", str(tmp_path / "out"))
    doc = json.loads((tmp_path / "out" / "ring.path.json").read_text())
    assert doc["digits"][0]["snapped"] is False
    np.testing.assert_array_equal(model.predict(ring_image(), snap=False)[0].parameters, doc["digits"][0]["parameters"])


def test_a_number_is_read_left_to_right_as_the_command_line_reads_it(model, xtask, tmp_path):
    # Three dark rings side by side on a 240 × 120 sheet, given right to left: read left to
    # right, each on its own ring, the same document as the command line's.
    centres = [(180.0, 62.0), (120.0, 58.0), (60.0, 60.0)]
    rings = [ring_image(size=240, centre=c, radii=(11.0, 16.0)).astype(np.int32) for c in centres]
    pixels = np.max(rings, axis=0)[:120].astype(np.uint8)
    pixels = 255 - pixels
    reading = model.predict(pixels)
    assert len(reading) == 3 and len(reading.text) == 3
    xs = [p.bbox[0] for p in reading]
    assert xs == sorted(xs) and abs((reading[0].bbox[0] + reading[0].bbox[2]) / 2 - 60) < 3
    for p, (cx, cy) in zip(reading, sorted(centres)):
        r = np.hypot((p.path[:, 0] - cx) / 11, (p.path[:, 1] - cy) / 16)
        assert np.max(np.abs(r - 1.0)) * 11 < 2.0
    write_png_gray(tmp_path / "rings.png", pixels)
    xtask("predict", str(tmp_path / "rings.png"), "--out", str(tmp_path / "out"))
    text = (tmp_path / "out" / "rings.path.json").read_text()
    assert reading.document(str(tmp_path / "rings.png"), json.loads(text)["model"]) == text


def test_polarity_can_be_forced(model):
    light = ring_image()
    assert model.predict(light)[0].ink == "light-strokes"
    assert model.predict(255 - light, invert=True)[0].ink == "dark-ink"
    np.testing.assert_allclose(model.predict(light.astype(np.float64) / 255)[0].path, model.predict(light)[0].path, atol=1e-4)


def test_a_sampled_trajectory_follows_the_quintic_schedule():
    a = np.linspace(0, 2 * np.pi, 400)
    aldmp = im2path.AlDmp.fit(np.c_[20 + 10 * np.sin(a), 20 - 15 * np.cos(a) + 15], optimal=True)
    tr = im2path.robot.sample(aldmp, duration=2.0, dt=0.01)
    t = tr["t"]
    assert t.shape == (201,) and t[-1] == 2.0
    r = t / 2.0
    np.testing.assert_allclose(tr["s"], 10 * r**3 - 15 * r**4 + 6 * r**5, atol=1e-12)
    y, _, _ = aldmp.integrate(np.clip(tr["s"], 0, 1))
    np.testing.assert_allclose(tr["position"], y, atol=1e-9)
    np.testing.assert_allclose(tr["velocity"][[0, -1]], 0.0, atol=1e-9)
    # Velocity against central differences of position.
    fd = (tr["position"][2:] - tr["position"][:-2]) / 0.02
    assert np.abs(tr["velocity"][1:-1] - fd).max() < 1e-2 * np.abs(fd).max()


def test_limits_give_the_shortest_duration_on_whole_steps():
    aldmp = im2path.AlDmp.fit(np.c_[np.linspace(0, 30, 100), np.zeros(100)], optimal=True)
    shortest = im2path.robot.shortest_duration(aldmp, max_speed=20.0, max_acceleration=100.0)
    tr = im2path.robot.sample(aldmp, limits=(20.0, 100.0), dt=0.01)
    assert tr["t"][-1] == pytest.approx(np.ceil(shortest / 0.01 - 1e-9) * 0.01, abs=1e-12)
    speed = np.linalg.norm(tr["velocity"], axis=1)
    accel = np.linalg.norm(tr["acceleration"], axis=1)
    assert speed.max() <= 20.0 * (1 + 1e-3) and accel.max() <= 100.0 * (1 + 1e-3)
    # A straight 30 px line under the quintic peaks at 1.875 L / T (the fit's speed along
    # the line is uniform to a fraction of a percent): the speed limit binds.
    assert shortest == pytest.approx(max(1.875 * 30 / 20.0, np.sqrt(5.7735 * 30 / 100.0)), rel=1e-2)


def test_written_segments_rest_at_the_corner_and_lift_between_strokes():
    line = lambda a, b: im2path.AlDmp.fit(np.linspace(a, b, 60), optimal=True)
    down, across, apart = line([5, 5], [5, 30]), line([5, 30], [25, 30]), line([35, 5], [35, 30])
    limits = (50.0, 500.0)
    one = im2path.robot.write([down, across], limits=limits)
    assert one["position"].shape[1] == 3 and one["pen_down"].dtype == np.bool_
    assert one["pen_down"].all(), "one stroke turning a corner: the pen stays down"
    # At rest at the start, at the end, and at the corner (where the first segment ends).
    first = im2path.robot.sample(down, limits=limits)
    corner = len(first["t"]) - 1
    speed = np.linalg.norm(one["velocity"], axis=1)
    assert speed[0] < 1e-12 and speed[-1] < 1e-12 and speed[corner] < 1e-12
    # The plane: 2 mm per unit, image y down is table y negative.
    np.testing.assert_allclose(one["position"][0], [0.002 * down.start[0], -0.002 * down.start[1], 0.0], atol=1e-12)
    two = im2path.robot.write([down, across, apart], limits=limits)
    lifts = np.count_nonzero(two["pen_down"][:-1] & ~two["pen_down"][1:])
    assert lifts == 1 and two["position"][:, 2].max() == pytest.approx(0.02)
    # The pen-up moves within the travel limits, by default three times the writing speed and
    # its acceleration (150 units/s and 500 units/s² at 2 mm per unit: 0.3 m/s, 1 m/s²); given
    # slower ones, no pen-up sample is faster, and the trajectory takes longer.
    def peaks(tr):
        up = ~tr["pen_down"]
        return np.linalg.norm(tr["velocity"][up], axis=1).max(), np.linalg.norm(tr["acceleration"][up], axis=1).max()
    v, a = peaks(two)
    assert v <= 0.3 * (1 + 1e-9) and a <= 1.0 * (1 + 1e-9), (v, a)
    slow = im2path.robot.write([down, across, apart], limits=limits, travel=(10.0, 100.0))
    v, a = peaks(slow)
    assert v <= 0.02 * (1 + 1e-9) and a <= 0.2 * (1 + 1e-9), (v, a)
    assert slow["t"][-1] > two["t"][-1]


def test_segments_with_other_dmp_constants_are_refused():
    points = np.linspace([5, 5], [5, 30], 60)
    ours = im2path.AlDmp.fit(points)
    other = im2path.AlDmp.fit(points, config=im2path.Config(n_basis=20))
    with pytest.raises(im2path.Error, match=r"segments\[1\] has other DMP constants"):
        im2path.robot.write([ours, other], limits=(50.0, 500.0))


def test_a_poor_trace_is_read_again_unless_read_once_as_on_the_command_line(model, xtask, tmp_path):
    # The MNIST check sheet, 15 digits: some of them are traced poorly at first and read again
    # with their crop seen smaller (docs/nets.md "Reading a poor trace again, smaller").
    # read_once=True reads as `predict --read-once` does, the default as `predict` does, to
    # the last bit of the document, and the two readings differ.
    sheet = REPO / "data" / "mnist-check" / "digits.png"
    pixels = read_png_gray(sheet)
    texts = {}
    for once in (False, True):
        out = tmp_path / ("once" if once else "again")
        xtask("predict", str(sheet), "--out", str(out), *(["--read-once"] if once else []))
        text = (out / "digits.path.json").read_text()
        reading = model.predict(pixels, read_once=once)
        assert reading.document(str(sheet), json.loads(text)["model"]) == text
        texts[once] = text
    assert texts[True] != texts[False]
