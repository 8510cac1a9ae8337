"""rig.bootstrap: what each replicate draws, on exact synthetic fits (no scan noise), so that
the spread of a sample parameter is the one source under test."""

from dataclasses import replace

import numpy as np
import pytest

from transpec3d.rig.bootstrap import BootstrapInputs, bootstrap_samples
from transpec3d.rig.scale import decide_scale
from transpec3d.stereo.bootstrap import StereoLinearisation

NOMINAL_CENTRES = np.array([[-30.0, 31.0, 0.0], [31.0, 29.5, 0.0], [-28.5, -29.0, 0.0],
                            [30.5, -27.5, 0.0]])
RADIUS_MM = 20.0
DELTA_ALPHA_DEG = 31.4
RAW_CAMERAS = (np.eye(3), np.zeros(5), np.eye(3), np.zeros(5), np.eye(3),
               np.array([-130.0, 0.0, 0.0]))
REPLICATES = 400


def _hemisphere(centre: np.ndarray) -> tuple:
    """Exact points on the upper half of a sphere about `centre`, its centre and radius."""
    polar, azimuth = np.meshgrid(np.linspace(0.1, 1.4, 10), np.linspace(0, 2 * np.pi, 24,
                                                                          endpoint=False))
    directions = np.column_stack([np.sin(polar.ravel()) * np.cos(azimuth.ravel()),
                                  np.sin(polar.ravel()) * np.sin(azimuth.ravel()),
                                  np.cos(polar.ravel())])
    return centre + RADIUS_MM * directions, centre, RADIUS_MM


def _plane(normal: np.ndarray) -> tuple:
    """Exact points of a prism face through (0, 0, 500) with unit `normal`, and the normal."""
    u = np.cross(normal, [0.0, 0.0, 1.0])
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)
    a, b = np.meshgrid(np.linspace(-20, 20, 9), np.linspace(-15, 15, 7))
    return np.array([0.0, 0.0, 500.0]) + a.reshape(-1, 1) * u + b.reshape(-1, 1) * v, normal


@pytest.fixture(scope="module")
def exact_inputs() -> BootstrapInputs:
    """A rig whose fits are exact: every replicate equals the nominal rig unless the table's
    σ_α or the sphere bar's scales give it a spread."""
    turns = np.deg2rad(np.arange(0.0, 360.0, 20.0))
    balls = np.column_stack([40 * np.cos(turns), 40 * np.sin(turns), np.full(turns.size, 30.0)])
    first = np.array([0.0, -1.0, 0.0])
    angle = np.deg2rad(DELTA_ALPHA_DEG)
    turned = np.array([[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0],
                       [0, 0, 1]]) @ first
    hemispheres = tuple(_hemisphere(centre) for centre in NOMINAL_CENTRES)
    return BootstrapInputs(ball_centres_gt=balls, prism_faces=(_plane(first), _plane(turned)),
                           hemispheres_sensor1=hemispheres, hemispheres_sensor2=hemispheres,
                           nominal_centres=NOMINAL_CENTRES, bar_scales=(), scale_policy="auto",
                           scale_factor=1.0, specimen_angle_deg=DELTA_ALPHA_DEG, stereo=None)


def _turn_deg(T_wcs_to_s: np.ndarray, reference: np.ndarray) -> float:
    """Angle (degrees) of the rotation from `reference` to `T_wcs_to_s` about the z axis."""
    relative = T_wcs_to_s[:3, :3] @ reference[:3, :3].T
    return float(np.degrees(np.arctan2(relative[1, 0], relative[0, 0])))


def test_exact_fits_give_identical_replicates(exact_inputs):
    samples = bootstrap_samples(exact_inputs, RAW_CAMERAS, 5, seed=1)
    assert np.ptp([s.delta_alpha_deg for s in samples]) < 1e-9
    assert np.ptp([s.T_wcs_to_s for s in samples], axis=0).max() < 1e-9
    assert all(s.scale_factor == 1.0 for s in samples)


def test_table_repeatability_enters_each_of_the_four_moves(exact_inputs):
    """Δα is the prism's two moves apart and the specimen's turn to α_S sensor1's scan at 0
    and sensor2's: each is off by the difference of two moves' errors, σ = √2 σ_α."""
    sigma_deg = 0.01
    nominal = bootstrap_samples(exact_inputs, RAW_CAMERAS, 1)[0]
    samples = bootstrap_samples(replace(exact_inputs, table_angle_sigma_deg=sigma_deg),
                                RAW_CAMERAS, REPLICATES, seed=2)
    delta_alpha = np.array([s.delta_alpha_deg for s in samples]) - nominal.delta_alpha_deg
    turns = np.array([_turn_deg(s.T_wcs_to_s, nominal.T_wcs_to_s) for s in samples])
    for errors in (delta_alpha, turns):
        assert abs(errors.mean()) < 0.2 * sigma_deg
        assert errors.std(ddof=1) == pytest.approx(np.sqrt(2) * sigma_deg, rel=0.12)
    # the specimen's turn and Δα draw from different moves
    assert abs(np.corrcoef(delta_alpha, turns)[0, 1]) < 0.2


def test_scale_factor_kept_at_one_is_not_drawn_again(exact_inputs):
    """Four poses within their noise of 1: ``auto`` keeps 1, and so does every replicate
    (drawing the poses again would find some draws of nearly equal poses significant)."""
    scales = (1 + 2e-5, 1 - 1e-5, 1 + 4e-5, 1 - 3e-5)
    assert not decide_scale(list(scales), "auto").applied
    samples = bootstrap_samples(replace(exact_inputs, bar_scales=scales), RAW_CAMERAS, 64,
                                seed=3)
    assert all(s.scale_factor == 1.0 for s in samples)
    assert np.ptp([s.T_wcs_to_s for s in samples], axis=0).max() < 1e-9


def test_applied_scale_factor_spreads_by_its_standard_error(exact_inputs):
    scales = (1.0003 + 1e-5, 1.0003 - 2e-5, 1.0003 + 3e-5, 1.0003 - 2e-5)
    decision = decide_scale(list(scales), "auto")
    assert decision.applied
    inputs = replace(exact_inputs, bar_scales=scales, scale_factor=decision.factor)
    drawn = np.array([s.scale_factor
                      for s in bootstrap_samples(inputs, RAW_CAMERAS, REPLICATES, seed=4)])
    assert abs(drawn.mean() - decision.factor) < 0.2 * decision.standard_error
    assert drawn.std(ddof=1) == pytest.approx(decision.standard_error, rel=0.12)


def test_no_replicates_give_no_samples(exact_inputs):
    assert bootstrap_samples(exact_inputs, RAW_CAMERAS, 0) == ()


def _linearised_stereo(rng) -> StereoLinearisation:
    """A stereo linearisation about `RAW_CAMERAS`, all 24 parameters free (fx fy cx cy and
    five distortion coefficients per camera, rotation vector, T), with a random
    well-conditioned normal matrix."""
    basis = np.eye(24)
    factor = rng.standard_normal((basis.shape[1], basis.shape[1]))
    return StereoLinearisation(nominal=RAW_CAMERAS, basis=basis,
                               normal=factor @ factor.T + np.eye(basis.shape[1]),
                               residual_variance=0.02**2)


def test_gaussian_draws_have_the_model_moments_exactly(exact_inputs):
    """The stereo step and the table moves of 32 replicates: their sample mean is the
    nominal and their sample covariance the model's, not a χ² scatter about it."""
    stereo = _linearised_stereo(np.random.default_rng(5))
    sigma_deg = 0.01
    inputs = replace(exact_inputs, stereo=stereo, table_angle_sigma_deg=sigma_deg)
    samples = bootstrap_samples(inputs, RAW_CAMERAS, 32, seed=6)
    translations = np.array([s.sensor2_raw[5] for s in samples]) - RAW_CAMERAS[5]
    covariance = stereo.basis @ (stereo.residual_variance * np.linalg.inv(stereo.normal)) \
        @ stereo.basis.T
    np.testing.assert_allclose(translations.mean(axis=0), 0, atol=1e-12)
    np.testing.assert_allclose(translations.T @ translations / 32, covariance[-3:, -3:],
                               rtol=1e-9)
    nominal = bootstrap_samples(exact_inputs, RAW_CAMERAS, 1)[0]
    delta_alpha = np.array([s.delta_alpha_deg for s in samples]) - nominal.delta_alpha_deg
    assert abs(delta_alpha.mean()) < 1e-12
    assert delta_alpha.std() == pytest.approx(np.sqrt(2) * sigma_deg, rel=1e-9)


def test_fewer_replicates_than_gaussian_parameters_draw_plainly(exact_inputs):
    """Five replicates cannot match 24 stereo parameters' moments: plain draws, still
    about the nominal."""
    stereo = _linearised_stereo(np.random.default_rng(7))
    samples = bootstrap_samples(replace(exact_inputs, stereo=stereo), RAW_CAMERAS, 5, seed=8)
    translations = np.array([s.sensor2_raw[5] for s in samples]) - RAW_CAMERAS[5]
    assert len(samples) == 5
    assert 0 < np.abs(translations).max() < 1.0
    assert abs(translations.mean(axis=0)).max() > 1e-6
