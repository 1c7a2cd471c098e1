"""Formations from images (issue 12): a logo or silhouette's figure as contours, read with
OpenCV from real PNG/JPEG files written here."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from swarmpaint.errors import InputDataError
from swarmpaint.swarm.contours import fill_area
from swarmpaint.swarm.formation_files import read_image_contours

SIZE_PX = 400
CENTRE = (200, 200)
OUTER_PX, INNER_PX = 150, 70


def _ring(path: Path, ink: int = 0, paper: int = 255) -> Path:
    """A filled ring, ``ink`` on ``paper``, with three specks of dust."""
    image = np.full((SIZE_PX, SIZE_PX), paper, np.uint8)
    cv2.circle(image, CENTRE, OUTER_PX, ink, -1)
    cv2.circle(image, CENTRE, INNER_PX, paper, -1)
    for x, y in ((20, 20), (380, 30), (30, 370)):
        cv2.circle(image, (x, y), 2, ink, -1)
    assert cv2.imwrite(str(path), image)
    return path


def _radii(contour) -> np.ndarray:
    return np.linalg.norm(contour.points_m[:, :2], axis=1)


@pytest.mark.parametrize(("name", "ink", "paper"), [("ring.png", 0, 255), ("ring.jpg", 255, 0)])
def test_a_ring_gives_its_two_outlines_dark_on_light_or_light_on_dark(tmp_path, name, ink, paper):
    contours = read_image_contours(_ring(tmp_path / name, ink, paper))
    # Specks are left out; the outer outline and the hole remain, centred, closed, y up.
    assert len(contours) == 2
    assert all(c.closed for c in contours)
    outer, inner = sorted(contours, key=lambda c: -_radii(c).mean())
    np.testing.assert_allclose(_radii(outer), OUTER_PX, atol=2.0)
    np.testing.assert_allclose(_radii(inner), INNER_PX + 1, atol=2.0)
    # Simplified, not every boundary pixel: a circle of 150 px in a few dozen points.
    assert 20 <= len(outer.points_m) <= 120


def test_filling_an_image_ring_leaves_its_hole_empty(tmp_path):
    contours = read_image_contours(_ring(tmp_path / "ring.png"))
    slots = fill_area(contours, 20.0)  # pixels: the caller scales to metres
    r = np.linalg.norm(slots[:, :2], axis=1)
    assert r.min() > INNER_PX
    assert r.max() < OUTER_PX
    # The ring's area at a 20 px hexagonal pitch (346 px^2 a point) holds about 160 points.
    ring_area = np.pi * (OUTER_PX**2 - INNER_PX**2)
    assert abs(len(slots) - ring_area / (20.0**2 * np.sqrt(3) / 2)) < 25


def test_the_opaque_part_of_a_transparent_image_is_the_figure(tmp_path):
    image = np.zeros((SIZE_PX, SIZE_PX, 4), np.uint8)  # transparent black everywhere
    cv2.rectangle(image, (100, 150), (300, 250), (0, 0, 0, 255), -1)  # an opaque black bar
    path = tmp_path / "bar.png"
    cv2.imwrite(str(path), image)
    (bar,) = read_image_contours(path)
    np.testing.assert_allclose(np.ptp(bar.points_m[:, :2], axis=0), [200, 100], atol=1.0)


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"", "cannot be decoded"),
        (b"\x89PNG not really", "cannot be decoded"),
        ("blank", "shows no filled figure"),
    ],
)
def test_an_image_without_a_figure_is_one_line(tmp_path, content, message):
    path = tmp_path / "figure.png"
    if content == "blank":
        cv2.imwrite(str(path), np.full((50, 50), 255, np.uint8))
    else:
        path.write_bytes(content)
    with pytest.raises(InputDataError, match=message) as info:
        read_image_contours(path)
    assert "\n" not in str(info.value)
    assert str(path) in str(info.value)


def test_a_large_image_is_traced_smaller_in_its_own_pixels_and_specks_are_not_traced(tmp_path):
    """4400 px wide: traced at 2000 px, the bar's outline still measures 2000 x 1000 image
    pixels. A million specks (a 2000 px checkerboard, the pattern whose tracing took
    gigabytes) are no figure."""
    image = np.full((2200, 4400), 255, np.uint8)
    image[600:1600, 1200:3200] = 0
    path = tmp_path / "large.png"
    cv2.imwrite(str(path), image)
    (bar,) = read_image_contours(path)
    np.testing.assert_allclose(np.ptp(bar.points_m[:, :2], axis=0), [2000, 1000], atol=5.0)
    specks = np.full((2000, 2000), 255, np.uint8)
    specks[::2, ::2] = 0
    cv2.imwrite(str(path), specks)
    with pytest.raises(InputDataError, match="shows no filled figure"):
        read_image_contours(path)


def test_a_huge_image_is_refused_before_it_is_decoded(tmp_path, png_claiming):
    path = tmp_path / "bomb.png"
    path.write_bytes(png_claiming(20_000, 20_000))
    with pytest.raises(InputDataError, match=r"bomb.png is too large"):
        read_image_contours(path)


def test_a_fully_transparent_image_shows_nothing_whatever_its_colours_hold(tmp_path):
    image = np.zeros((SIZE_PX, SIZE_PX, 4), np.uint8)
    image[:, :, :3] = 255
    cv2.circle(image, CENTRE, OUTER_PX, (0, 0, 0, 0), -1)  # a circle in the colours, all clear
    path = tmp_path / "hidden.png"
    cv2.imwrite(str(path), image)
    with pytest.raises(InputDataError, match="shows no filled figure"):
        read_image_contours(path)


def test_an_opaque_image_with_alpha_is_read_by_its_colours(tmp_path):
    """Alpha of 254 in one pixel is still opaque: the figure is the black circle, not the frame."""
    image = np.full((SIZE_PX, SIZE_PX, 4), 255, np.uint8)
    cv2.circle(image, CENTRE, OUTER_PX, (0, 0, 0, 255), -1)
    image[0, 0, 3] = 254
    path = tmp_path / "opaque.png"
    cv2.imwrite(str(path), image)
    (circle,) = read_image_contours(path)
    np.testing.assert_allclose(_radii(circle), OUTER_PX, atol=2.0)
