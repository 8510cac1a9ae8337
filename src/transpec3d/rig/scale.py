"""Sensor2's length scale from sphere-bar scans (a VDI/VDE 2634-2 style check).

The scale factor is ``nominal / measured`` centre distance: multiplying sensor2's lengths
by it gives true millimetres (see :class:`transpec3d.rig.model.Rig` for where it is
applied). The paper measures it in one plane; with several bar poses across the measuring
volume :func:`fit_scale_model` fits a low-order model of the factor over position and
reports how much it varies.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from transpec3d.errors import TranspecError
from transpec3d.geometry.fit import SphereFit, fit_sphere
from transpec3d.geometry.segment import segment_spheres

_RADIUS_TOLERANCE_MM = 0.5
_FIXED_RADIUS_ROUNDS = 2
_ROD_CONE_DEG = 40.0


@dataclass(frozen=True, eq=False)
class SphereBarFit:
    """One sphere-bar pose as sensor2 measured it.

    Attributes
    ----------
    spheres : tuple of SphereFit
        The two sphere fits (free radius: probing errors form and size).
    distance : float
        Measured centre distance (mm, sensor2's lengths), from the fixed-radius centres.
    nominal_distance : float
        Calibrated centre distance (mm).
    """

    spheres: tuple[SphereFit, SphereFit]
    distance: float
    nominal_distance: float

    @property
    def scale(self) -> float:
        """``nominal / measured`` distance."""
        return self.nominal_distance / self.distance

    @property
    def spacing_error(self) -> float:
        """Sphere-spacing error ``measured - nominal`` (mm)."""
        return self.distance - self.nominal_distance

    @property
    def midpoint(self) -> np.ndarray:
        """Middle of the two free-fit centres (mm), where this pose samples the scale."""
        return (self.spheres[0].centre + self.spheres[1].centre) / 2.0


@dataclass(frozen=True, eq=False)
class ScaleModel:
    """Scale factor as a polynomial of degree ≤ 1 in position (sensor2 frame, mm).

    Attributes
    ----------
    terms : tuple of str
        Names of the terms: ``"1"`` and any of ``"x"``, ``"y"``, ``"z"``, the linear ones
        in coordinates relative to `origin`.
    coefficients : ndarray
        One per term (per mm for the linear ones); the first is the factor at `origin`.
    origin : ndarray (3,)
        Mean position of the poses (mm).
    residuals : ndarray (K,)
        Measured minus modelled factor for each pose.
    """

    terms: tuple[str, ...]
    coefficients: np.ndarray
    origin: np.ndarray
    residuals: np.ndarray

    @property
    def rms(self) -> float:
        """RMS of the residuals (dimensionless)."""
        return float(np.sqrt(np.mean(self.residuals**2)))

    def predict(self, positions: np.ndarray) -> np.ndarray:
        """Modelled factor at positions (N, 3)."""
        return _design(np.atleast_2d(positions) - self.origin, self.terms) @ self.coefficients


def fit_sphere_bar(points: np.ndarray, distance_mm: float, diameters_mm, *,
                   fit_threshold: float, seed: int = 0) -> SphereBarFit:
    """Find the bar's two spheres in a scan and measure their centre distance.

    The spheres are found and characterised with free radii; the distance comes from
    centres refitted with the radius fixed to the calibrated one in sensor2's lengths
    (nominal / scale, iterated with the scale), which removes the strong correlation of
    centre and radius on a visible cap and makes the distance several times more precise;
    the refit leaves out each sphere's points within 40° of the rod's direction.

    Raises
    ------
    TranspecError
        Fewer than two spheres of the nominal diameters in the scan.
    """
    points = np.asarray(points, dtype=float)
    radius = float(np.mean(diameters_mm)) / 2.0
    spheres = segment_spheres(points, radius, fit_threshold=fit_threshold,
                              radius_tolerance=_RADIUS_TOLERANCE_MM, seed=seed).spheres
    if len(spheres) < 2:
        raise TranspecError(f"found {len(spheres)} of the 2 bar spheres of diameter "
                            f"{2 * radius:.3f} mm")
    first, second = spheres[:2]
    centres = [first.centre, second.centre]
    for _ in range(_FIXED_RADIUS_ROUNDS):
        scale = float(distance_mm) / np.linalg.norm(centres[0] - centres[1])
        centres = [fit_sphere(_away_from_rod(points[s.inliers], own, other),
                              radius=radius / scale).centre
                   for s, own, other in ((first, *centres), (second, *centres[::-1]))]
    distance = float(np.linalg.norm(centres[0] - centres[1]))
    return SphereBarFit(spheres=(first, second), distance=distance,
                        nominal_distance=float(distance_mm))


def _away_from_rod(points: np.ndarray, centre: np.ndarray, other: np.ndarray) -> np.ndarray:
    """Drop the points of a bar sphere within the cone around the rod's attachment, where
    the rod's own surface comes close to the sphere's and would pull the centre inwards."""
    towards = (other - centre) / np.linalg.norm(other - centre)
    offsets = points - centre
    cosine = offsets @ towards / np.linalg.norm(offsets, axis=1)
    return points[cosine < np.cos(np.deg2rad(_ROD_CONE_DEG))]


SCALE_POLICIES = ("auto", "always", "never")
#: Two-sided false-alarm rate of ``auto``: that of three standard deviations of a normal.
_FALSE_ALARM = math.erfc(3.0 / math.sqrt(2.0))


@dataclass(frozen=True)
class ScaleDecision:
    """The scale factor to apply, from the per-pose factors and a policy.

    Attributes
    ----------
    factor : float
        What to multiply sensor2's lengths by (1.0 when not applied).
    mean : float
        Mean of the per-pose factors.
    standard_error : float or None
        Standard error of that mean (None for a single pose).
    applied : bool
        Whether `factor` is the measured mean.
    """

    factor: float
    mean: float
    standard_error: float | None
    applied: bool


def decide_scale(factors, policy: str = "auto") -> ScaleDecision:
    """Whether to apply the measured scale factor.

    ``"always"`` applies the mean factor, ``"never"`` keeps 1.0 and only reports it;
    ``"auto"`` applies it when it differs from 1 by more than its standard error (over the
    n poses) times Student's t quantile with n - 1 degrees of freedom at the false-alarm
    rate of three normal standard deviations (0.27 %, two-sided; 9.2 standard errors for
    four poses, 19.2 for three), or when there is a single pose (whose noise cannot be
    judged). The standard error is itself estimated from the n poses: three of them put a
    true factor of 1 beyond three standard errors in 5.8 % of captures with four poses
    (3 of 72 simulated ones). A factor within its own noise of 1 would only add that noise
    to every length: on a sensor 600 mm away, 3·10⁻⁵ moves the wcs by 18 µm.
    """
    if policy not in SCALE_POLICIES:
        raise TranspecError(f"scale policy must be one of {', '.join(SCALE_POLICIES)}, "
                            f"got {policy!r}")
    factors = np.asarray(factors, dtype=float).ravel()
    mean = float(np.mean(factors))
    error = float(np.std(factors, ddof=1) / np.sqrt(len(factors))) if len(factors) > 1 else None
    significant = error is None or abs(mean - 1.0) > error * _t_quantile(len(factors) - 1)
    applied = policy == "always" or (policy == "auto" and significant)
    return ScaleDecision(factor=mean if applied else 1.0, mean=mean, standard_error=error,
                         applied=applied)


def _t_quantile(degrees_of_freedom: int) -> float:
    """Student's t beyond which ``auto`` applies a factor (upper tail ``_FALSE_ALARM / 2``);
    scipy.stats is imported here, not with the module (0.9 s, which every process that
    loads a rig would pay)."""
    from scipy.stats import t as student_t

    return float(student_t.isf(_FALSE_ALARM / 2.0, degrees_of_freedom))


def fit_scale_model(positions: np.ndarray, factors: np.ndarray) -> ScaleModel:
    """Least-squares scale model across the volume from K bar poses.

    The model grows with the data: a constant for one or two poses, constant + depth (z)
    for three or four, constant + x + y + z from five on, so that at least one degree of
    freedom is left for the residual.
    """
    positions = np.atleast_2d(np.asarray(positions, dtype=float))
    factors = np.asarray(factors, dtype=float).ravel()
    if len(factors) == 0 or len(positions) != len(factors):
        raise TranspecError("the scale model needs one position per scale factor")
    terms = ("1",) if len(factors) < 3 else ("1", "z") if len(factors) < 5 else ("1", "x", "y", "z")
    origin = positions.mean(axis=0)
    design = _design(positions - origin, terms)
    coefficients, *_ = np.linalg.lstsq(design, factors, rcond=None)
    return ScaleModel(terms=terms, coefficients=coefficients, origin=origin,
                      residuals=factors - design @ coefficients)


def _design(positions: np.ndarray, terms: tuple[str, ...]) -> np.ndarray:
    columns = {"1": np.ones(len(positions)), "x": positions[:, 0], "y": positions[:, 1],
               "z": positions[:, 2]}
    return np.column_stack([columns[t] for t in terms])
