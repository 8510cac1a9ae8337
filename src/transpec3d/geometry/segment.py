"""Segmentation of a specimen cloud into spheres (balls or hemisphere caps).

Strategy, robust to a background plane, a base plate and scattered outliers:

1. remove the dominant planes one after the other (RANSAC, :func:`remove_planes`) while a
   plane still holds a large share of the remaining points and is flat within the noise;
2. split the rest into connected components on a k-d tree (neighbours closer than a few
   times the typical point spacing, :func:`connected_components`);
3. in every component large enough, find spheres one after the other by RANSAC with the
   nominal radius, refit each with a free radius and keep those whose radius is within a
   tolerance of the nominal one; a component that holds two spheres joined by something
   else (a sphere bar's rod) yields both.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components as _graph_components
from scipy.spatial import cKDTree

from transpec3d.errors import TranspecError
from transpec3d.geometry.fit import PlaneFit, SphereFit, fit_plane, fit_sphere

_LINK_SPACINGS = 4.0
#: Points of the sample whose spacings bound typical_spacing's search.
_SPACING_SAMPLE = 1000
#: Above this share of points outside the largest group of near pairs, connected_components
#: searches all pairs at once (the two-stage search then costs more than it saves).
_MOST_OUTSIDE = 0.1
_MAX_SPHERES_PER_COMPONENT = 4
#: RANSAC draws per sphere search before a component is taken to hold no more spheres; each
#: draw misses a sphere of a fifth of its component's points about 1 % of the time (4-point
#: samples on a small cap: a bar scan of the simulator's seed 20 lost both its spheres).
_SEARCH_DRAWS = 3
#: Seed offset between those draws (apart from the offsets of a component's successive
#: searches, so that a first draw is what it always was).
_DRAW_SEED_STRIDE = 1000
_FLAT_RMS_FRACTION = 0.3


@dataclass(frozen=True, eq=False)
class Segmentation:
    """Result of :func:`segment_spheres`.

    Attributes
    ----------
    spheres : list of SphereFit
        Accepted spheres, most inliers first; each ``inliers`` mask is over the input cloud.
    planes : list of PlaneFit
        Removed planes, in removal order; masks over the input cloud.
    """

    spheres: list[SphereFit]
    planes: list[PlaneFit]


def remove_planes(points: np.ndarray, threshold: float, *, min_fraction: float = 0.2,
                  max_planes: int = 3, seed: int = 0) -> tuple[list[PlaneFit], np.ndarray]:
    """Remove dominant planes one after the other.

    Parameters
    ----------
    points : ndarray (N, 3)
        Cloud (mm); NaN rows are ignored.
    threshold : float
        Inlier distance of a plane (mm).
    min_fraction : float
        A plane is removed only while it holds at least this share of the remaining points
        and its inliers are flat (RMS below 0.3 `threshold`; a strip of a cylinder or a
        sphere inside the band is not).
    max_planes : int
        Upper bound on the planes removed.
    seed : int
        RANSAC seed.

    Returns
    -------
    planes : list of PlaneFit
        Removed planes (masks over the whole input).
    remaining : ndarray of bool (N,)
        Finite points on none of them.
    """
    points = np.asarray(points, dtype=float)
    remaining = np.all(np.isfinite(points), axis=1)
    planes: list[PlaneFit] = []
    for index in range(max_planes):
        candidates = np.flatnonzero(remaining)
        if len(candidates) < 3:
            break
        try:
            plane = fit_plane(points[candidates], ransac_threshold=threshold, seed=seed + index)
        except TranspecError:
            break
        # A curved surface crossing the band fills it evenly (RMS about threshold / √3); a
        # real plane's residuals are the sensor noise, far inside it.
        if (plane.inlier_count < min_fraction * len(candidates)
                or plane.rms > _FLAT_RMS_FRACTION * threshold):
            break
        mask = np.zeros(len(points), dtype=bool)
        mask[candidates[plane.inliers]] = True
        planes.append(PlaneFit(plane.normal, plane.point, plane.residuals, mask))
        remaining &= np.abs(plane.distances(points)) > threshold
    return planes, remaining


def largest_patch(points: np.ndarray, plane: PlaneFit, threshold: float, *,
                  seed: int = 0) -> PlaneFit:
    """Refit `plane` on the largest connected patch of its inliers.

    The inlier band of an infinite plane also catches points of every other surface it
    crosses; the patch is the planar face itself, so its residuals measure flatness.

    Parameters
    ----------
    points : ndarray (N, 3)
        The cloud `plane` was fitted to (mm).
    plane : PlaneFit
        A fit whose ``inliers`` mask is over `points`.
    threshold : float
        RANSAC inlier distance of the refit (mm).
    seed : int
        RANSAC seed.
    """
    indices = np.flatnonzero(plane.inliers)
    patch = indices[connected_components(points[indices]) == 0]
    fit = fit_plane(points[patch], ransac_threshold=threshold, seed=seed)
    inliers = np.zeros(len(points), dtype=bool)
    inliers[patch[fit.inliers]] = True
    return PlaneFit(fit.normal, fit.point, fit.residuals, inliers)


def connected_components(points: np.ndarray, link_distance: float | None = None) -> np.ndarray:
    """Label the points (N, 3) by connected components of the "closer than" graph.

    Parameters
    ----------
    points : ndarray (N, 3)
        Finite points (mm).
    link_distance : float, optional
        Two points closer than this (mm) are connected. Default: four times the median
        nearest-neighbour distance, which bridges the sampling gaps but not the space
        between separate objects.

    Returns
    -------
    labels : ndarray of int (N,)
        Component label per point, 0 for the largest component, 1 for the next, ...
    """
    points = np.asarray(points, dtype=float)
    if len(points) == 0:
        return np.zeros(0, dtype=int)
    tree = cKDTree(points, balanced_tree=False)  # built in half the time, searched as fast
    if link_distance is None:
        link_distance = _LINK_SPACINGS * typical_spacing(points, tree)
    # The pairs within half the link distance (a quarter as many) already join most points of
    # a large surface; a pair within the link distance that they leave out joins two points
    # of the largest group they form, which changes nothing, or has a point outside it: only
    # those points' neighbours are searched. The components are those of all pairs within
    # the distance. Where many points are outside it, all pairs are searched.
    near = tree.query_pairs(link_distance / 2.0, output_type="ndarray")
    labels = _labels(len(points), near[:, 0], near[:, 1])
    outside = np.flatnonzero(labels != np.argmax(np.bincount(labels)))
    if len(outside) > _MOST_OUTSIDE * len(points):
        pairs = tree.query_pairs(link_distance, output_type="ndarray")
        labels = _labels(len(points), pairs[:, 0], pairs[:, 1])
    elif len(outside):
        far = cKDTree(points[outside]).sparse_distance_matrix(tree, link_distance,
                                                              output_type="ndarray")
        labels = _labels(len(points), np.concatenate([near[:, 0], outside[far["i"]]]),
                         np.concatenate([near[:, 1], far["j"]]))
    sizes = np.bincount(labels)
    rank = np.empty_like(sizes)
    rank[np.argsort(-sizes, kind="stable")] = np.arange(len(sizes))
    return rank[labels]


def _labels(count: int, first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """Component label (count,) of each point of the graph of edges ``first[k]-second[k]``,
    numbered in the order of each component's first point."""
    graph = csr_matrix((np.ones(len(first), dtype=np.float64), (first, second)),
                       shape=(count, count))
    return _graph_components(graph, directed=False)[1]


def typical_spacing(points: np.ndarray, tree: cKDTree | None = None) -> float:
    """Median distance (mm) from a point to its nearest neighbour."""
    tree = cKDTree(points) if tree is None else tree
    # The searches stop at twice the median of a sample's spacings (a fifth faster): the
    # points whose neighbour is farther, at infinity, sort above the median as they would
    # at their distance, so it is exact while they are fewer than half, else searched in full.
    sample = points[::max(1, len(points) // _SPACING_SAMPLE)]
    bound = 2.0 * np.median(tree.query(sample, k=2)[0][:, 1])
    spacing = float(np.median(tree.query(points, k=2, distance_upper_bound=bound)[0][:, 1]))
    if not np.isfinite(spacing):
        spacing = float(np.median(tree.query(points, k=2)[0][:, 1]))
    if not spacing > 0:
        raise TranspecError("the cloud's points coincide: cannot estimate the point spacing")
    return spacing


def segment_spheres(points: np.ndarray, radius: float, *, fit_threshold: float,
                    plane_threshold: float | None = None, radius_tolerance: float | None = None,
                    min_points: int = 100, seed: int = 0) -> Segmentation:
    """Find the spheres of nominal `radius` in a cloud with planes and outliers.

    Parameters
    ----------
    points : ndarray (N, 3)
        Cloud (mm); NaN rows are ignored.
    radius : float
        Nominal sphere radius (mm), used to accept or reject each candidate.
    fit_threshold : float
        RANSAC inlier distance of the sphere fits (mm), a few times the sensor noise.
    plane_threshold : float, optional
        Inlier distance for plane removal (mm); default ``3 * fit_threshold``, generous so
        that plane noise does not leave a fringe that links objects.
    radius_tolerance : float, optional
        Largest accepted ``|fitted radius - radius|`` (mm); default 5 % of `radius`.
    min_points : int
        Smallest component or sphere (points) considered.
    seed : int
        RANSAC seed.

    Returns
    -------
    Segmentation
    """
    points = np.asarray(points, dtype=float)
    plane_threshold = 3.0 * fit_threshold if plane_threshold is None else plane_threshold
    radius_tolerance = 0.05 * radius if radius_tolerance is None else radius_tolerance
    planes, remaining = remove_planes(points, plane_threshold, seed=seed)
    spheres: list[SphereFit] = []
    candidates = np.flatnonzero(remaining)
    if len(candidates) >= min_points:
        labels = connected_components(points[candidates])
        for label in range(int(labels.max()) + 1):
            component = candidates[labels == label]
            if len(component) < min_points:
                break  # labels are sorted by size
            spheres += _spheres_in(points, component, radius, fit_threshold, radius_tolerance,
                                   min_points, seed)
    spheres.sort(key=lambda sphere: -sphere.inlier_count)
    return Segmentation(spheres=spheres, planes=planes)


def _spheres_in(points, component, radius, threshold, tolerance, min_points, seed):
    """Spheres found one after the other in one component (indices into `points`).

    Each search is a RANSAC fit with the radius fixed to the nominal one, so that other
    shapes in the component (a rod, a plate edge) cannot win; the sphere is then refitted
    with a free radius on the points near it and accepted if that radius is nominal. A
    search that finds none draws again (:data:`_SEARCH_DRAWS` in all) before the component
    is taken to hold no more.
    """
    found = []
    left = component
    for attempt in range(_MAX_SPHERES_PER_COMPONENT):
        if len(left) < min_points:
            break
        for draw in range(_SEARCH_DRAWS):
            hit = _sphere_search(points, left, radius, threshold, tolerance, min_points,
                                 seed + attempt + _DRAW_SEED_STRIDE * draw)
            if hit is not None:
                break
        else:
            break
        sphere, inliers = hit
        mask = np.zeros(len(points), dtype=bool)
        mask[inliers] = True
        found.append(SphereFit(sphere.centre, sphere.radius, sphere.residuals, mask))
        left = np.setdiff1d(left, inliers, assume_unique=True)
    return found


def _sphere_search(points, left, radius, threshold, tolerance, min_points, seed):
    """One RANSAC search for a sphere of nominal `radius` among the points `left`: the free
    fit and its inliers (indices into `points`), or None."""
    try:
        fixed = fit_sphere(points[left], radius=radius, ransac_threshold=threshold, seed=seed)
        near = left[np.abs(_distances_to(fixed, points[left])) <= threshold + tolerance]
        sphere = fit_sphere(points[near], ransac_threshold=threshold, seed=seed)
    except TranspecError:
        return None
    if sphere.inlier_count < min_points or abs(sphere.radius - radius) > tolerance:
        return None
    return sphere, near[sphere.inliers]


def _distances_to(sphere: SphereFit, points: np.ndarray) -> np.ndarray:
    return np.linalg.norm(points - sphere.centre, axis=1) - sphere.radius
