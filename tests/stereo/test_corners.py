"""Corner refinement on the edges through a corner, on hand-made checkerboards whose exact
corners are known (box-filtered by fine supersampling, turned and sheared, with noise)."""

import numpy as np
import pytest

from transpec3d.stereo.corners import refine_corners

SQUARE_PX = 24.0
INNER = (5, 4)


def _board_image(origin, axes, size=(220, 220), samples=8, noise=0.0, seed=0):
    """Grey image (H, W) of a checkerboard whose inner corner (i, j) is at ``origin + i *
    axes[0] + j * axes[1]`` (px), each pixel the mean of samples × samples points (a box
    filter, exact for edges along the pixel grid at multiples of 1 / samples px), and the
    exact corners (cols·rows, 2) row by row."""
    width, height = size
    ys, xs = np.mgrid[0:height, 0:width].astype(float)
    to_board = np.linalg.inv(np.column_stack(axes))
    offsets = (np.arange(samples) + 0.5) / samples - 0.5
    image = np.zeros((height, width))
    for dx in offsets:
        for dy in offsets:
            u, v = to_board @ np.stack([(xs + dx - origin[0]).ravel(), (ys + dy - origin[1]).ravel()])
            dark = (np.floor(u) + np.floor(v)) % 2 == 1
            image += np.where(dark, 30.0, 220.0).reshape(height, width)
    image /= samples**2
    image += np.random.default_rng(seed).normal(0.0, noise, image.shape)
    j, i = np.mgrid[0:INNER[1], 0:INNER[0]]
    corners = origin + np.outer(i.ravel(), axes[0]) + np.outer(j.ravel(), axes[1])
    return image, corners


def _turned(angle_deg, shear=0.0):
    angle = np.deg2rad(angle_deg)
    first = SQUARE_PX * np.array([np.cos(angle), np.sin(angle)])
    second = SQUARE_PX * np.array([-np.sin(angle + shear), np.cos(angle + shear)])
    return first, second


@pytest.mark.parametrize("angle_deg, shear", [(0.0, 0.0), (12.0, 0.0), (-20.0, 0.15),
                                              (47.0, -0.2)])
def test_refined_corners_come_to_the_exact_ones_from_a_pixel_away(angle_deg, shear):
    axes = _turned(angle_deg, shear)
    image, exact = _board_image(np.array([70.25, 48.75]), axes)
    start = exact + np.random.default_rng(1).uniform(-0.5, 0.5, exact.shape)
    refined = refine_corners(image, start, INNER)
    assert np.abs(refined - exact).max() < 0.01
    assert np.abs(start - exact).max() > 0.3  # the start was really off


def test_with_noise_the_refined_corners_are_better_than_a_pixel_grid_start():
    image, exact = _board_image(np.array([60.6, 45.2]), _turned(20.0, 0.1), noise=1.0, seed=3)
    refined = refine_corners(image, np.rint(exact), INNER)
    rms = np.sqrt(((refined - exact) ** 2).sum(axis=1).mean())
    assert rms < 0.02


def test_a_corner_whose_edges_leave_the_image_keeps_its_position():
    image, exact = _board_image(np.array([2.0, 40.0]), _turned(0.0), size=(150, 150))
    start = exact + 0.2
    refined = refine_corners(image, start, INNER)
    left_column = np.arange(0, len(exact), INNER[0])
    assert np.array_equal(refined[left_column], start[left_column])
    others = np.setdiff1d(np.arange(len(exact)), left_column)
    assert np.abs(refined[others] - exact[others]).max() < 0.01


def test_a_flat_image_keeps_every_corner():
    start = np.array([[20.0, 20.0], [40.0, 20.0], [20.0, 40.0], [40.0, 40.0]])
    assert np.array_equal(refine_corners(np.full((60, 60), 128.0), start, (2, 2)), start)
