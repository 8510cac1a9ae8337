"""Bootstrap samples of a calibrated rig: the joint distribution of its parameters.

Each replicate resamples every input of ``calibrate`` and runs the chain of fits again from
the fits' nominal results, so the correlations between the parameters (the axis, Δα,
``T_wcs_to_gt``, ``T_wcs_to_s``, the stereo cameras) come out as they arise:

- the ball scans of the axis fit are resampled with replacement (whole scans: each gives
  one centre; the drawn centres keep the turning order that orients the axis);
- the stereo calibration's corners (detected once) are moved by noise of its residuals'
  variance and re-fitted (:mod:`transpec3d.stereo.bootstrap`: the parametric bootstrap, one
  Gauss–Newton step per replicate; too few views to resample them);
- a scale factor the sphere bar's decision applied is drawn about itself with the standard
  error of the poses' mean; a factor it kept at 1 stays (below);
- a hemisphere or a prism face is one of four (or two), too few to resample, so the
  *points* of each fit are resampled instead, with Poisson(1) weights (the Poisson
  bootstrap, which approximates the multinomial one for thousands of points). A prism face
  is refitted exactly (weighted centroid and covariance); a hemisphere takes one weighted
  Gauss–Newton step from its fit, exact to first order for shifts of a few µm on a 20 mm
  sphere. RANSAC's inlier sets are kept: resampling them would only redo the segmentation.

The table's angle repeatability σ_α (``capture.yaml`` ``table.angle_sigma_deg``) is not in
any scan's scatter: the prism's two positions and the specimen's two (sensor1's scan at 0,
which defines the wcs, and sensor2's at α_S) are one table move each, so each replicate
draws N(0, σ_α²) for each of the four moves; Δα gets the difference of the prism's two, the
specimen's turn α_S the difference of its two.

The Gaussian draws of all replicates (the stereo step, the four table moves, the scale
factor) are made together with exact sample moments (:func:`_matched_normals`): each
column's mean is 0 and their covariance over the replicates the identity. ``annotate``
takes each pixel's calibration variance over the samples; of plain draws that variance of a
linear function scatters as χ²_{S-1}/S about the true one, which costs the 95 % interval
1.3 points of coverage at S = 32 (93.7 %, a t distribution's), and the stereo step carries
most of the calibration variance. With matched moments the Gaussian parts' variance of any
linear function is exact; only the resampled fits (the axis, hemispheres, prism faces) keep
their sampling scatter.

Where ``auto`` keeps the factor at 1 (the bar's mean within its noise of it),
sensor2's lengths are its own and no replicate changes them. Taking the decision again on
the four poses drawn with replacement flipped it in up to 14 of 32 replicates on the
simulator (a draw of nearly equal poses has a tiny standard error), each moving the wcs by
the factor's 20-60 µm at 600 mm: a spread of the bar's resampling, not of the rig, which
kept 1.

What the bootstrap cannot see, it does not report: a bias shared by every scan of a sensor
(sensor1's material bias; the glass ball's against the specimens' coating), the table's
wobble, sensor2's own scale error where the bar confirms 1, and the sensor2 clouds'
dependence on the stereo calibration they were triangulated with.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from transpec3d.geometry.frame import frame_from_layout
from transpec3d.geometry.transform import invert_transform
from transpec3d.rig.angle import rotary_angle_deg
from transpec3d.rig.axis import MIN_AXIS_SCANS, turning_axis
from transpec3d.rig.chain import T_wcs_to_s_from_specimen
from transpec3d.rig.model import RigSample, TurningAxis
from transpec3d.rig.scale import decide_scale

__all__ = ["BootstrapInputs", "bootstrap_samples", "sensor1_noise_mm"]

_TABLE_MOVES = 4  # the prism's two and the specimen's two (sensor1's scan, sensor2's view)


@dataclass(frozen=True, eq=False)
class BootstrapInputs:
    """What ``calibrate`` fitted, kept for its bootstrap replicates.

    Attributes
    ----------
    ball_centres_gt : ndarray (N, 3)
        Ball centres of the axis scans in turning order, sensor1's frame gt (mm).
    prism_faces : tuple of (ndarray (M, 3), ndarray (3,))
        For both prism scans, the face's inlier points (mm) and its fitted normal.
    hemispheres_sensor1, hemispheres_sensor2 : tuple of (ndarray (M, 3), centre, radius)
        The inlier points of the four hemisphere fits s0..s3 of each sensor's specimen scan
        (sensor2's multiplied by the nominal scale factor), with the fitted centre and
        radius (mm).
    nominal_centres : ndarray (4, 3)
        The specimen's nominal hemisphere centres (mm).
    bar_scales : tuple of float
        Scale factor of each sphere-bar pose; empty without bar scans.
    scale_policy : str
        ``calibration.apply_scale_factor`` (:func:`~transpec3d.rig.scale.decide_scale`).
    scale_factor : float
        The nominal scale factor applied to sensor2's hemisphere scan.
    specimen_angle_deg : float or None
        α_S when the capture gives it; None when it is each replicate's Δα.
    stereo : StereoLinearisation or None
        The stereo calibration's views (None for a given ``sensor2.yaml``: then every
        sample keeps the nominal cameras).
    table_angle_sigma_deg : float
        The table's angle repeatability σ_α (degrees; 0: unknown).
    """

    ball_centres_gt: np.ndarray
    prism_faces: tuple
    hemispheres_sensor1: tuple
    hemispheres_sensor2: tuple
    nominal_centres: np.ndarray
    bar_scales: tuple
    scale_policy: str
    scale_factor: float
    specimen_angle_deg: float | None
    stereo: object | None
    table_angle_sigma_deg: float = 0.0


def bootstrap_samples(inputs: BootstrapInputs, sensor2_raw: tuple, replicates: int, *,
                      seed: int = 0) -> tuple[RigSample, ...]:
    """Draw `replicates` bootstrap samples of the rig's parameters.

    Parameters
    ----------
    inputs : BootstrapInputs
        The calibration's fits.
    sensor2_raw : tuple of ndarray
        ``(K1, D1, K2, D2, R, T)`` of the nominal stereo calibration, kept by every sample
        when `inputs` has no stereo views.
    replicates : int
        Number of samples (>= 0).
    seed : int
        Seed of the resampling; the same seed gives the same samples.

    Returns
    -------
    tuple of RigSample

    Examples
    --------
    ``calibrate`` builds the inputs from its fits (:mod:`transpec3d.pipeline.calibrate`);
    no replicates give no samples:

    >>> bootstrap_samples(None, (), 0)
    ()
    """
    if replicates == 0:
        return ()
    rng = np.random.default_rng(seed)
    stereo_columns = 0 if inputs.stereo is None else inputs.stereo.free_parameters
    # the stereo step, then the four table moves, then the scale factor
    gaussian = _matched_normals(rng, replicates, stereo_columns + _TABLE_MOVES + 1)
    axes = _axis_replicates(inputs.ball_centres_gt, rng, replicates)
    samples = []
    for axis_gt, drawn in zip(axes, gaussian, strict=True):
        scale = _scale_replicate(inputs, drawn[-1])
        T_wcs_to_gt = frame_from_layout(_hemisphere_replicate(inputs.hemispheres_sensor1, rng),
                                        inputs.nominal_centres)
        centres_s = _hemisphere_replicate(inputs.hemispheres_sensor2, rng)
        T_spec_to_s = frame_from_layout(centres_s * (scale / inputs.scale_factor),
                                        inputs.nominal_centres)
        normals = [_plane_normal_replicate(points, normal, rng)
                   for points, normal in inputs.prism_faces]
        # the prism's two table moves and the specimen's turn from 0 to α_S, off by their errors
        prism_errors, specimen_error = _table_errors(
            inputs.table_angle_sigma_deg, drawn[stereo_columns:stereo_columns + _TABLE_MOVES])
        delta_alpha = (rotary_angle_deg(normals[0], normals[1], axis_gt.direction)
                       + prism_errors[1] - prism_errors[0])
        point, direction = axis_gt.transformed(invert_transform(T_wcs_to_gt))
        specimen_angle = specimen_error + (delta_alpha if inputs.specimen_angle_deg is None
                                           else inputs.specimen_angle_deg)
        T_wcs_to_s = T_wcs_to_s_from_specimen(T_spec_to_s, point, direction, specimen_angle)
        samples.append(RigSample(sensor2_raw=_stereo_replicate(inputs.stereo, sensor2_raw,
                                                               drawn[:stereo_columns]),
                                 axis=TurningAxis(point=point, direction=direction),
                                 delta_alpha_deg=delta_alpha, T_wcs_to_gt=T_wcs_to_gt,
                                 T_wcs_to_s=T_wcs_to_s, scale_factor=scale))
    return tuple(samples)


def _matched_normals(rng, rows: int, columns: int) -> np.ndarray:
    """Standard normal draws (rows, columns) with exact sample moments: every column's mean
    0 and ``Zᵀ Z / rows`` the identity (moment matching; Boyle, Broadie and Glasserman
    1997), whenever ``rows > columns``; plain draws otherwise (too few rows to match).

    The draws are centred and whitened by the symmetric inverse square root of their
    sample covariance, which moves each row the least.

    Examples
    --------
    >>> import numpy as np
    >>> draws = _matched_normals(np.random.default_rng(0), 32, 5)
    >>> bool(np.allclose(draws.mean(axis=0), 0) and np.allclose(draws.T @ draws / 32, np.eye(5)))
    True
    """
    draws = rng.standard_normal((rows, columns))
    if rows <= columns:
        return draws
    draws -= draws.mean(axis=0)
    variances, directions = np.linalg.eigh(draws.T @ draws / rows)
    return draws @ (directions / np.sqrt(variances)) @ directions.T


def _table_errors(sigma_deg: float, normals: np.ndarray) -> tuple[np.ndarray, float]:
    """Angle errors (degrees) of the prism's two table moves, and of the specimen's turn from
    sensor1's scan at 0 to sensor2's at α_S (the difference of those two moves' errors),
    from four standard normal draws."""
    errors = sigma_deg * normals
    return errors[:2], float(errors[3] - errors[2])


def sensor1_noise_mm(spheres) -> float:
    """Sensor1's noise along its rays (mm) from the residuals of its sphere fits.

    A point moved by ε along its ray lies ``r = ε cos θ`` off the sphere, θ between the ray
    (from the origin of the frame, sensor1's camera centre) and the surface normal; the
    least-squares estimate of the noise is then ``σ² = Σ r² / Σ cos² θ``, pooled over the
    fits. (The plain RMS of r, the noise along the normal, under-states σ by the mean cos θ.)

    Parameters
    ----------
    spheres : iterable of (ndarray (M, 3), ndarray (3,), float)
        Each fit's inlier points, centre and radius (mm), in sensor1's frame.

    Examples
    --------
    Points seen head on (rays along the normals) give back the RMS of their residuals:

    >>> import numpy as np
    >>> points = np.array([[0.0, 0, 99.99], [0.0, 0, 100.01]])
    >>> round(sensor1_noise_mm([(points, np.array([0.0, 0, 120]), 20.0)]), 6)
    0.01
    """
    squared, cosines = 0.0, 0.0
    for points, centre, radius in spheres:
        offsets = points - centre
        distance = np.linalg.norm(offsets, axis=1)
        rays = points / np.linalg.norm(points, axis=1)[:, None]
        squared += float(np.sum((distance - radius) ** 2))
        cosines += float(np.sum((np.einsum("ij,ij->i", offsets, rays) / distance) ** 2))
    return float(np.sqrt(squared / cosines))


def _axis_replicates(centres: np.ndarray, rng, replicates: int) -> list:
    """Axis fits (gt) of resampled ball scans, each with >= 3 distinct scans, in turning
    order (sorted indices: a repeated scan adds no turn, so the orientation holds)."""
    axes = []
    while len(axes) < replicates:
        drawn = np.sort(rng.integers(0, len(centres), len(centres)))
        if np.unique(drawn).size >= MIN_AXIS_SCANS:
            axes.append(turning_axis(centres[drawn]))
    return axes


def _scale_replicate(inputs: BootstrapInputs, normal: float) -> float:
    """The applied scale factor drawn about itself with its standard error, ``f + se ·
    normal``; the nominal factor where the decision kept 1, or one pose left no standard
    error."""
    if not inputs.bar_scales:
        return inputs.scale_factor
    decision = decide_scale(list(inputs.bar_scales), inputs.scale_policy)
    if not decision.applied or decision.standard_error is None:
        return inputs.scale_factor
    return decision.factor + decision.standard_error * float(normal)


def _hemisphere_replicate(hemispheres, rng) -> np.ndarray:
    """Centres (4, 3) of the hemisphere fits on Poisson-weighted points (one Gauss–Newton
    step from each fit, minus the step of unit weights, which a converged fit makes ~0)."""
    centres = []
    for points, centre, radius in hemispheres:
        offsets = points - centre
        distance = np.linalg.norm(offsets, axis=1)
        jacobian = np.column_stack([-offsets / distance[:, None], -np.ones(len(points))])
        residual = distance - radius

        def step(weights):
            weighted = jacobian * weights[:, None]
            return -np.linalg.solve(weighted.T @ jacobian, weighted.T @ residual)

        shift = step(rng.poisson(1.0, len(points)).astype(float)) - step(np.ones(len(points)))
        centres.append(centre + shift[:3])
    return np.array(centres)


def _plane_normal_replicate(points: np.ndarray, normal: np.ndarray, rng) -> np.ndarray:
    """Unit normal of the least-squares plane through Poisson-weighted points, oriented as
    `normal`."""
    weights = rng.poisson(1.0, len(points)).astype(float)
    centred = points - (weights @ points) / weights.sum()
    covariance = (centred * weights[:, None]).T @ centred
    fitted = np.linalg.eigh(covariance)[1][:, 0]
    return fitted if fitted @ normal >= 0 else -fitted


def _stereo_replicate(stereo, nominal: tuple, normals: np.ndarray) -> tuple:
    if stereo is None:
        return nominal
    return stereo.replicate(normals)
