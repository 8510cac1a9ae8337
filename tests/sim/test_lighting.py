"""Optics of the tracer against textbook values, and the emitter layout of a scene."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from transpec3d.geometry.transform import apply_transform
from transpec3d.sim.config import build_true_rig, default_sim_config
from transpec3d.sim.lighting import (blinn_phong, emitter_positions, fresnel_dielectric,
                                     lambert, reflect, refract)

angles = st.floats(0.0, 89.0)
indices = st.floats(1.0, 2.5)


def test_fresnel_normal_incidence_and_grazing():
    assert fresnel_dielectric(1.0, 1.0, 1.5) == pytest.approx(0.04)
    assert fresnel_dielectric(1.0, 1.5, 1.0) == pytest.approx(0.04)
    assert fresnel_dielectric(0.0, 1.0, 1.5) == pytest.approx(1.0)


def test_fresnel_at_brewster_angle_only_s_is_reflected():
    n = 1.5
    brewster = math.atan(n)
    cos_i = math.cos(brewster)
    cos_t = math.cos(math.asin(math.sin(brewster) / n))
    r_s = (cos_i - n * cos_t) / (cos_i + n * cos_t)
    assert fresnel_dielectric(cos_i, 1.0, n) == pytest.approx(r_s ** 2 / 2)


def test_total_internal_reflection_beyond_the_critical_angle():
    critical = math.asin(1.0 / 1.5)
    assert fresnel_dielectric(math.cos(critical + 0.01), 1.5, 1.0) == 1.0
    assert fresnel_dielectric(math.cos(critical - 0.01), 1.5, 1.0) < 1.0
    ok, *_ = refract(math.sin(critical + 0.01), 0.0, math.cos(critical + 0.01),
                     0.0, 0.0, -1.0, 1.5, 1.0)
    assert not ok


@settings(max_examples=60, deadline=None)
@given(angles, indices)
def test_fresnel_is_reciprocal(angle_deg, n):
    """Light crossing the interface either way is reflected alike (θi outside, θt inside)."""
    theta_i = math.radians(angle_deg)
    theta_t = math.asin(math.sin(theta_i) / n)
    assert fresnel_dielectric(math.cos(theta_i), 1.0, n) == pytest.approx(
        fresnel_dielectric(math.cos(theta_t), n, 1.0), abs=1e-12)


@settings(max_examples=60, deadline=None)
@given(angles, st.floats(0.0, 6.28), indices, indices)
def test_refraction_obeys_snell(angle_deg, azimuth, n1, n2):
    theta = math.radians(angle_deg)
    d = np.array([math.sin(theta) * math.cos(azimuth), math.sin(theta) * math.sin(azimuth),
                  -math.cos(theta)])
    normal = np.array([0.0, 0.0, 1.0])
    ok, tx, ty, tz = refract(*d, *normal, n1, n2)
    sin_t = n1 / n2 * math.sin(theta)
    assert ok == (sin_t < 1.0)
    if ok:
        t = np.array([tx, ty, tz])
        assert np.linalg.norm(t) == pytest.approx(1.0)
        assert tz < 0.0                                         # goes on through
        assert math.hypot(tx, ty) == pytest.approx(sin_t, abs=1e-9)
        assert np.dot(np.cross(d, normal), t) == pytest.approx(0.0, abs=1e-9)  # coplanar


def test_reflect_mirrors_about_the_normal():
    assert reflect(0.6, 0.0, -0.8, 0.0, 0.0, 1.0) == pytest.approx((0.6, 0.0, 0.8))
    assert reflect(0.6, 0.0, -0.8, 0.0, 0.0, -1.0) == pytest.approx((0.6, 0.0, 0.8))


def test_lambert_and_blinn_phong_peaks():
    assert lambert(0.0, 0.0, 1.0, 0.6, 0.0, 0.8) == pytest.approx(0.8)
    assert lambert(0.0, 0.0, 1.0, 0.6, 0.0, -0.8) == 0.0
    # light in the mirror direction of the viewer: the half vector is the normal
    assert blinn_phong(0, 0, 1, -0.6, 0, 0.8, 0.6, 0, 0.8, 100.0) == pytest.approx(108 / 8)
    assert blinn_phong(0, 0, 1, -0.6, 0, 0.8, 0.6, 0, -0.8, 100.0) == 0.0
    off_peak = blinn_phong(0, 0, 1, -0.6, 0, 0.8, 0.8, 0, 0.6, 100.0)
    assert 0.0 < off_peak < 108 / 8 * 0.5


def test_emitters_alternate_sides_and_are_reproducible():
    rig = build_true_rig(default_sim_config(), 0.25)
    positions = emitter_positions(7, rig, np.random.default_rng(3))
    assert positions.shape == (7, 3)
    assert np.array_equal(positions, emitter_positions(7, rig, np.random.default_rng(3)))
    in_s = apply_transform(rig.T_wcs_to_s, positions)
    midpoint_x = 0.5 * (-rig.sensor2.R.T @ rig.sensor2.T)[0]
    assert np.all(in_s[0::2, 0] < midpoint_x) and np.all(in_s[1::2, 0] > midpoint_x)
    scene_distance = np.linalg.norm(rig.T_wcs_to_s[:3, 3])
    ring = np.hypot(in_s[:, 0] - midpoint_x, in_s[:, 1])
    assert np.all((ring > 0.3 * scene_distance) & (ring < 0.65 * scene_distance))
    assert len({tuple(np.round(p, 6)) for p in positions}) == 7
