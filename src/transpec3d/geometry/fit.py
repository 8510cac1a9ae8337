"""Least-squares fits of planes and spheres in 3D, with an optional RANSAC stage.

docs/design.md §4.1. Every fit returns a frozen result holding its parameters, the signed
residuals of the inliers and the inlier mask over the input points; ``rms``,
``residual_range`` and ``inlier_count`` derive from them. Points are ``(N, 3)`` float64 in
mm. With ``ransac_threshold`` (mm) a RANSAC search over minimal samples (MSAC cost) picks the
inliers first, and the final least-squares fit is repeated on the points within the
threshold of the refined model until that set stops changing (:mod:`._robust`). Circles
are in :mod:`~transpec3d.geometry.circle`, rigid registration
(:func:`~transpec3d.geometry.transform.fit_rigid`) beside the transforms.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from transpec3d.errors import TranspecError
from transpec3d.geometry._robust import _FitQuality, _as_points, _robust_fit

__all__ = ["PlaneFit", "SphereFit", "fit_plane", "fit_sphere"]


@dataclass(frozen=True, eq=False)
class PlaneFit(_FitQuality):
    """A plane ``normal · p = normal · point``.

    Attributes
    ----------
    normal : ndarray (3,)
        Unit normal; its sign is arbitrary (orient it with :meth:`oriented_towards`).
    point : ndarray (3,)
        Centroid of the inliers (mm).
    residuals : ndarray (M,)
        Signed distances of the M inliers along `normal` (mm).
    inliers : ndarray of bool (N,)
        Which input points the fit used.
    """

    normal: np.ndarray
    point: np.ndarray
    residuals: np.ndarray
    inliers: np.ndarray

    def distances(self, points: np.ndarray) -> np.ndarray:
        """Signed distances (N,) of points (N, 3) along the normal (mm)."""
        return (np.asarray(points, dtype=float) - self.point) @ self.normal

    def oriented_towards(self, viewpoint: np.ndarray) -> PlaneFit:
        """The same plane with its normal pointing to the side of `viewpoint` (3,)."""
        if (np.asarray(viewpoint, dtype=float) - self.point) @ self.normal >= 0:
            return self
        return PlaneFit(-self.normal, self.point, -self.residuals, self.inliers)


@dataclass(frozen=True, eq=False)
class SphereFit(_FitQuality):
    """A sphere.

    Attributes
    ----------
    centre : ndarray (3,)
        Centre (mm).
    radius : float
        Radius (mm); the given one for a fixed-radius fit.
    residuals : ndarray (M,)
        ``|p - centre| - radius`` of the M inliers (mm).
    inliers : ndarray of bool (N,)
    """

    centre: np.ndarray
    radius: float
    residuals: np.ndarray
    inliers: np.ndarray


# --- plane ---------------------------------------------------------------------------------

def fit_plane(points: np.ndarray, *, ransac_threshold: float | None = None,
              seed: int = 0) -> PlaneFit:
    """Least-squares plane (SVD of the centred points), optionally after RANSAC.

    Parameters
    ----------
    points : ndarray (N, 3)
        At least 3 points (mm).
    ransac_threshold : float, optional
        Inlier distance (mm); without it every point is used.
    seed : int
        Seed of the RANSAC sampling, so that results are reproducible.
    """
    points = _as_points(points, 3, "plane")
    return _robust_fit(points, 3, _plane_lstsq, _plane_distances, _plane_result,
                       ransac_threshold, seed, _plane_candidates)


def _plane_candidates(samples: np.ndarray, points: np.ndarray):
    """Planes through 3-point samples (K, 3, 3): distances (K, M) and a model picker."""
    normals = np.cross(samples[:, 1] - samples[:, 0], samples[:, 2] - samples[:, 0])
    norms = np.linalg.norm(normals, axis=1)
    valid = norms > 1e-12
    normals = normals / np.where(valid, norms, 1.0)[:, None]
    distances = normals @ points.T - np.einsum("kj,kj->k", normals, samples[:, 0])[:, None]
    distances[~valid] = np.inf
    return distances, lambda k: (normals[k], samples[k, 0])


def _plane_lstsq(points: np.ndarray):
    """The plane's normal: the scatter matrix's eigenvector of the smallest eigenvalue (the
    squared singular values of the centred points, whose SVD takes 10x longer)."""
    centroid = points.mean(axis=0)
    centred = points - centroid
    squared, vectors = np.linalg.eigh(centred.T @ centred)
    if squared[1] <= 1e-24 * max(squared[2], 1e-300):
        return None
    return vectors[:, 0], centroid


def _plane_distances(model, points: np.ndarray) -> np.ndarray:
    normal, point = model
    return (points - point) @ normal


def _plane_result(model, points, inliers) -> PlaneFit:
    normal, point = model
    return PlaneFit(normal, point, _plane_distances(model, points[inliers]), inliers)


# --- sphere --------------------------------------------------------------------------------

def fit_sphere(points: np.ndarray, *, radius: float | None = None,
               ransac_threshold: float | None = None, seed: int = 0) -> SphereFit:
    """Sphere fit: algebraic start, then geometric Levenberg–Marquardt on ``|p - c| - r``.

    Parameters
    ----------
    points : ndarray (N, 3)
        At least 4 points (mm), e.g. the visible cap of a ball.
    radius : float, optional
        Fix the radius (mm) and fit the centre only.
    ransac_threshold : float, optional
        Inlier distance (mm) for a RANSAC stage over 4-point samples.
    seed : int
        Seed of the RANSAC sampling.
    """
    points = _as_points(points, 4, "sphere")
    fixed = None if radius is None else float(radius)
    if fixed is not None and not fixed > 0:
        raise TranspecError(f"sphere radius must be positive, got {radius}")

    def refine(sample):
        return _sphere_geometric(sample, fixed)

    def candidates(samples, pts):
        return _sphere_candidates(samples, pts, fixed)

    def result(model, pts, inliers):
        centre, r = model
        return SphereFit(centre, float(r), _sphere_distances(model, pts[inliers]), inliers)

    return _robust_fit(points, 4, refine, _sphere_distances, result, ransac_threshold, seed,
                       candidates)


def _kasa(local: np.ndarray):
    """Linear (Kåsa) fit of ``|p|² = 2 c·p + (r² - |c|²)`` to centred (N, D) points.

    Returns the centre (D,) in the points' frame and the radius, or None if degenerate.
    """
    dimension = local.shape[1]
    design = np.column_stack([2.0 * local, np.ones(len(local))])
    solution, _, rank, _ = np.linalg.lstsq(design, np.einsum("ij,ij->i", local, local),
                                           rcond=None)
    if rank < dimension + 1:
        return None
    centre = solution[:dimension]
    squared_radius = solution[dimension] + centre @ centre
    if not squared_radius > 0:
        return None
    return centre, float(np.sqrt(squared_radius))


def _sphere_algebraic(points: np.ndarray):
    """The linear (Kåsa) sphere on centred points; None if degenerate."""
    mean = points.mean(axis=0)
    fit = _kasa(points - mean)
    if fit is None:
        return None
    centre, radius = fit
    return centre + mean, radius


def _sphere_geometric(points: np.ndarray, fixed_radius: float | None):
    start = _sphere_algebraic(points)
    if start is None:
        return None
    centre0, radius0 = start
    mean = points.mean(axis=0)
    local = points - mean

    def split(x):
        return x[:3], (x[3] if fixed_radius is None else fixed_radius)

    def residuals(x):
        c, r = split(x)
        return np.linalg.norm(local - c, axis=1) - r

    def jacobian(x):
        c, _ = split(x)
        offsets = local - c
        unit = offsets / np.linalg.norm(offsets, axis=1)[:, None]
        if fixed_radius is None:
            return np.column_stack([-unit, -np.ones(len(local))])
        return -unit

    x0 = centre0 - mean
    if fixed_radius is None:
        x0 = np.append(x0, radius0)
    method = "lm" if len(points) >= len(x0) else "trf"
    solution = least_squares(residuals, x0, jac=jacobian, method=method, xtol=1e-12,
                             ftol=1e-12, gtol=1e-12)
    centre, radius = split(solution.x)
    if not (np.all(np.isfinite(centre)) and radius > 0):
        return None
    return centre + mean, float(radius)


def _sphere_candidates(samples: np.ndarray, points: np.ndarray, fixed_radius: float | None):
    """Spheres through 4-point samples (K, 4, 3): distances (K, M) and a model picker."""
    mean = samples.mean(axis=1, keepdims=True)
    local = samples - mean
    design = np.concatenate([2.0 * local, np.ones(local.shape[:2] + (1,))], axis=2)
    valid = np.abs(np.linalg.det(design)) > 1e-9 * np.max(np.abs(local), axis=(1, 2)) ** 3
    design[~valid] = np.eye(4)
    solution = np.linalg.solve(design, np.einsum("kij,kij->ki", local, local)[..., None])[..., 0]
    centres = solution[:, :3] + mean[:, 0]
    squared = solution[:, 3] + np.einsum("ki,ki->k", solution[:, :3], solution[:, :3])
    valid &= squared > 0
    radii = np.sqrt(np.where(valid, squared, 1.0))
    if fixed_radius is not None:
        radii = np.full(len(samples), fixed_radius)
    distances = np.linalg.norm(points[None] - centres[:, None], axis=2) - radii[:, None]
    distances[~valid] = np.inf
    return distances, lambda k: (centres[k], float(radii[k]))


def _sphere_distances(model, points: np.ndarray) -> np.ndarray:
    centre, radius = model
    return np.linalg.norm(points - centre, axis=1) - radius
