"""Per-pixel standard uncertainty u (k = 1, px) of the left ground truth (docs/design.md §4.9).

Each source is propagated to the disparity of the rectified left view and kept as its own
variance map (:class:`UncertaintyComponents`); u is the square root of their sum:

``sensor1_noise``
    sensor1 measures each point with a standard deviation σ (mm) along its viewing ray r
    (the gt frame is sensor1's camera, so the ray runs from the origin). Moving the point
    by σ along r changes its disparity ``d = f B / Z - doffs`` by ``Δd = -f B r_z / Z² σ``
    and moves it in the left image by ``Δx``; at a fixed pixel the surface's disparity
    changes by ``σ_d = Δd - ∇d · Δx`` (∇d the surface's disparity slope in the image, from
    the point's raster neighbours: :func:`cloud_disparity_slope`). Independent between
    points, TMRP's barycentric weights carry it into the pixel: ``u² = Σ wᵢ² σ_d,i²``
    (:func:`~transpec3d.raster.tmrp.tmrp`, ``point_variances``). σ is, in this order, the
    rig file's
    ``uncertainty.sensor1_noise_mm``, its ``sensor1.noise_sigma_mm``, or
    :data:`DEFAULT_SENSOR1_NOISE_MM` (sensor1's PLY files carry no per-point quality).
    That σ is the calibration specimens' (their hemisphere fits); on another material it is
    ``noise_factor`` times larger (the rig file's ``uncertainty.sensor1_materials``, from
    ``capture.yaml``'s ``sensor1.materials``), applied per pixel by the material mask.
``sensor1_bias``
    sensor1's heated layer lies deeper in some materials than in others; calibration on the
    specimens removes their coating's bias only, so on material m the points are off along
    their rays by a bias of standard uncertainty ``bias_sigma_mm`` (``sensor1_materials``).
    It is one offset for all points of a material: TMRP's weights carry it as
    ``σ_b Σ wᵢ s_i`` (s the fixed-pixel sensitivity ``σ_d / σ`` above, px/mm), not
    ``σ_b (Σ wᵢ² s_i²)^½`` — the per-point averaging that shrinks noise does not shrink it.
    Without a material mask a pixel's material is unknown and gets the largest
    ``noise_factor`` and ``bias_sigma_mm`` stated (a material the mask shows but the rig file
    does not state is taken as the specimens' coating: factor 1, no bias).
``sensor1_outliers``
    sensor1 returns a few gross outliers (millimetres off along the ray: a reflection, a
    second heated spot), which no Gaussian σ describes. A point is taken as possibly wrong
    by r when it is off both *every one* of its (at least three) eight raster neighbours
    and the midpoint of every opposite pair of them (the surface's linear prediction) by
    more than :data:`OUTLIER_SIGMAS` times that difference's noise (σ_d of the noisiest
    material stated); r is the smallest offset from a midpoint. A point on a slope is close
    to a midpoint, one on a corner of a depth step close to a neighbour on its own side:
    neither is taken. TMRP's weights carry ``Σ wᵢ |rᵢ|`` into the pixels around it
    (:func:`outlier_point_deviations`).
``interpolation``
    TMRP interpolates linearly across a triangle; where the surface curves, the error at the
    middle of an edge of raster length 1 is ``|Δ²d| / 8`` (Δ²d the second difference of
    the points' disparities along the raster: the ``h² f''/8`` of linear interpolation).
    Per point, ``(c_x + c_y) / 8`` with ``c`` the largest |Δ²d| of the three raster
    triples around the point along x and y that span no step (|Δ²d| at most
    :data:`EDGE_JUMP_PX` per raster step²: a step to another surface on one side does not
    count), the smallest where all three do, its noise part ``6 σ_d²`` removed. The
    largest, because a crease (two facets meeting between raster points i and i+1: a rim,
    a kink in a profile) puts its whole change of slope into the triples centred on i and
    i+1 and none into the others, and a crease across the raster passes through the cells
    of the points beside those too. The smallest of the three missed creases: on the
    simulator's objects the pixels where this term matters covered 80-92 % instead of
    95 %. (Where the curvature is as small as the noise, the largest of three noisy
    triples reads it about 1.4 times too large.) The triples span two raster steps
    (``|Δ²₂d| / 4``: 4x the signal, the same noise, so that a limb's curvature is not lost
    under sensor1's noise), capped at the one-step value plus 3 times its noise ``√6 σ_d``
    (a step beside the point is in the two-step triples, not in the one-step triple on its
    other side); one step where the point has no two-step triple. Projected with the
    disparity's own triangle weights (``extra_values``). A bound used as a standard
    uncertainty.
``occlusion_edge``
    Where a nearer surface ends in front of a farther one, TMRP's triangles of the near
    surface stop at its last raster point; its true edge lies up to one raster step beyond,
    over pixels the ground truth gives to the farther surface. Such a pixel shows either
    surface: its error is 0 or the jump between them. A pixel is taken as such when, within
    :data:`EDGE_RADIUS_STEPS` raster steps (the points' median spacing in the image) along
    one of the eight directions, the ground truth exceeds the pixel's surface continued
    linearly (from its neighbour on the other side) by more than :data:`EDGE_JUMP_PX`; the
    largest such excess is its bound (:func:`occlusion_edge_bounds`), used as a standard
    uncertainty (on the simulator these pixels are 0.07 % of the object pixels, and nearly
    all the ground truth's errors above 1 px).
``table_angle``
    The table stops at its angle with a repeatability σ_α (``uncertainty.table_angle_sigma_deg``):
    every pixel's surface point is carried to ``α ± h``; the error at a fixed pixel is
    ``e = Δd - ∇d · Δx`` (the point's disparity change less the image's disparity slope
    times its image shift), ``u = √2 σ_α |e| / 2h``: a scene is two stops, sensor1's scan at 0
    and sensor2's view at α, and each misses by its own error.
``calibration``
    With ``uncertainty.samples`` (candidate true rigs): each pixel's surface point is seen
    through each sample's chain and raw cameras and rectified with the nominal rig (as the
    data set's images are): ``e_k = (d_k - d_0) - ∇d · (x_k - x_0)``; the variance of
    ``e_k`` over the samples. These errors are smooth over the image (a shift, not
    noise), so the table-angle and calibration terms are computed on every
    :data:`FIELD_STRIDE_PX`-th pixel and their standard deviations interpolated bilinearly
    between the valid ones.

Pixels from the background fill (sensor2's own cloud, no error model) get
:data:`FILL_UNCERTAINTY_PX` instead of the two sensor1 terms; pixels without ground truth get
``+inf``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property, lru_cache

import cv2
import numpy as np

from transpec3d.annotate.params import AnnotateParams
from transpec3d.annotate.rasterise import rasterise_points
from transpec3d.dataset.materials import CODE_OF_KIND
from transpec3d.geometry.transform import apply_transform, rotate_vectors
from transpec3d.rig.chain import table_motion
from transpec3d.rig.model import Rig
from transpec3d.stereo.disparity import project_to_rectified

__all__ = [
    "DEFAULT_SENSOR1_NOISE_MM", "EDGE_JUMP_PX", "EDGE_RADIUS_STEPS", "FIELD_STRIDE_PX",
    "FILL_UNCERTAINTY_PX", "SOURCES", "occlusion_edge_bounds", "raster_step_px",
    "PointTerms", "UncertaintyComponents", "UncertaintyModel", "cloud_disparity_slope",
    "interpolation_point_bounds", "OUTLIER_SIGMAS", "outlier_point_deviations",
    "rasterise_with_point_terms", "scene_uncertainty", "sensor1_point_sensitivity",
    "sensor1_point_variances",
    "uncertainty_summary",
]

#: Every source, in the order the manifest lists them.
SOURCES = ("sensor1_noise", "sensor1_bias", "sensor1_outliers", "interpolation",
           "occlusion_edge", "table_angle", "calibration")
#: σ of sensor1 along its ray when the rig file gives none (mm): the order of the
#: calibration scans' fit residuals.
DEFAULT_SENSOR1_NOISE_MM = 0.02
#: u of a background-fill pixel (px): sensor2's active-stereo cloud has no error model.
FILL_UNCERTAINTY_PX = 0.5
#: A point off its neighbours' median by more than this many σ is a possible outlier.
OUTLIER_SIGMAS = 6.0
# Variances of the difference of two points, and of a point and the midpoint of two, in
# units of one point's noise variance.
_DIFFERENCE_VARIANCE = 2.0
_MIDPOINT_VARIANCE = 1.5
#: A surface nearer than the pixel's own continued linearly by more than this is another
#: surface (px of disparity).
EDGE_JUMP_PX = 1.0
#: How far beyond a near surface's last point its edge may lie, in raster steps (one step,
#: and half of one for the spread of the steps in the image).
EDGE_RADIUS_STEPS = 1.5
#: The table-angle and calibration terms are computed on every n-th pixel (px).
FIELD_STRIDE_PX = 8
# Half step of the table angle's central difference (degrees); the projection is smooth
# in the angle, so the difference is exact far below σ_α.
_TABLE_STEP_DEG = 0.01
# |second difference| / 8: the largest error of linear interpolation over one raster step.
_INTERPOLATION_DIVISOR = 8.0
# The curvature is read over two raster steps, where its second difference is 4x that over
# one and sensor1's noise in it the same (one step left the limbs' curvature under the
# noise); a two-step value above the one-step one by more than this many of the one-step
# difference's noise has a step to another surface in it, which the one-step triple on the
# point's other side does not.
_CURVATURE_CAP_SIGMAS = 3.0
# OpenCV's distortion coefficients: k1, k2, p1, p2, k3, k4, k5, k6, s1, s2, s3, s4, τx, τy
_DISTORTION_COEFFICIENTS = 14
_UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)


@dataclass(frozen=True)
class UncertaintyModel:
    """What a rig file tells about the chain's errors, resolved for annotate.

    Attributes
    ----------
    sensor1_noise_mm : float
        σ of sensor1 along its ray (mm).
    sensor1_noise_from : str
        Where it comes from: ``"rig uncertainty"``, ``"rig sensor1"`` or ``"default"``.
    table_angle_sigma_deg : float
        Table angle repeatability (degrees); 0 when unknown.
    samples : tuple of RigSample
        Candidate true rigs (may be empty).
    rig_has_uncertainty : bool
        Whether the rig file has an ``uncertainty:`` section at all.
    materials : dict
        Material code -> :class:`~transpec3d.rig.model.Sensor1Material` (may be empty).
    """

    sensor1_noise_mm: float
    sensor1_noise_from: str
    table_angle_sigma_deg: float = 0.0
    samples: tuple = ()
    rig_has_uncertainty: bool = False
    materials: dict = field(default_factory=dict)

    @classmethod
    def of_rig(cls, rig: Rig) -> UncertaintyModel:
        """The model of `rig` (an older rig file, without ``uncertainty:``, gives sensor1
        noise only).

        Examples
        --------
        >>> from transpec3d.rig.model import RigUncertainty
        >>> from types import SimpleNamespace
        >>> rig = SimpleNamespace(uncertainty=RigUncertainty("bootstrap", 0.03, 0.01),
        ...                       sensor1=None)
        >>> model = UncertaintyModel.of_rig(rig)
        >>> model.sensor1_noise_mm, model.sources[2:]
        (0.03, ('interpolation', 'occlusion_edge', 'table_angle'))
        """
        section = rig.uncertainty
        if section is not None and section.sensor1_noise_mm is not None:
            noise, origin = float(section.sensor1_noise_mm), "rig uncertainty"
        elif rig.sensor1 is not None:
            noise, origin = float(rig.sensor1.noise_sigma_mm), "rig sensor1"
        else:
            noise, origin = DEFAULT_SENSOR1_NOISE_MM, "default"
        if section is None:
            return cls(noise, origin)
        materials = {CODE_OF_KIND[kind]: figures
                     for kind, figures in section.sensor1_materials.items()}
        return cls(noise, origin, float(section.table_angle_sigma_deg), tuple(section.samples),
                   True, materials)

    @property
    def sources(self) -> tuple[str, ...]:
        """The sources u includes (of :data:`SOURCES`)."""
        included = {"sensor1_noise", "sensor1_outliers", "interpolation", "occlusion_edge"}
        if any(figures.bias_sigma_mm > 0 for figures in self.materials.values()):
            included.add("sensor1_bias")
        if self.table_angle_sigma_deg > 0:
            included.add("table_angle")
        if self.samples:
            included.add("calibration")
        return tuple(source for source in SOURCES if source in included)

    def material_maps(self, materials0, shape) -> tuple[np.ndarray, np.ndarray]:
        """sensor1's noise factor and bias σ (mm) per pixel, (H, W) each (or scalars).

        Parameters
        ----------
        materials0 : ndarray (H, W) uint8 or None
            The left view's material mask (codes of
            :data:`~transpec3d.dataset.materials.CODE_OF_KIND`); None: unknown, the largest
            figures stated.
        shape : (H, W)

        Examples
        --------
        >>> from transpec3d.rig.model import Sensor1Material
        >>> model = UncertaintyModel(0.03, "default", materials={3: Sensor1Material(2.0, 0.03)})
        >>> factor, bias = model.material_maps(np.array([[0, 3]], np.uint8), (1, 2))
        >>> factor.tolist(), bias.tolist()
        ([[1.0, 2.0]], [[0.0, 0.03]])
        """
        if not self.materials:
            return np.ones(shape), np.zeros(shape)
        if materials0 is None:
            return (np.full(shape, max(m.noise_factor for m in self.materials.values())),
                    np.full(shape, max(m.bias_sigma_mm for m in self.materials.values())))
        factor, bias = np.ones(256), np.zeros(256)
        for code, figures in self.materials.items():
            factor[code], bias[code] = figures.noise_factor, figures.bias_sigma_mm
        # cv2.LUT: the same lookup as indexing, several times faster on an image
        codes = np.ascontiguousarray(materials0, dtype=np.uint8)
        if codes.size == 0:  # cv2.LUT gives None for an empty image (a scene without GT)
            return factor[codes], bias[codes]
        return cv2.LUT(codes, factor), cv2.LUT(codes, bias)


@dataclass
class UncertaintyComponents:
    """The variance of each source (px², (H, W) each) of one scene's left ground truth.

    Held over the box of the valid pixels only (every variance is 0 outside it): the full
    maps of :attr:`variances` are made when first asked for; :meth:`total` and
    :meth:`shares` read the box.

    Attributes
    ----------
    box_variances : dict
        Source name (of :data:`SOURCES`, those included) -> variance map over `box`, finite
        where `valid`.
    valid : ndarray (H, W) bool
        Pixels with ground truth.
    box : tuple of slice
        The rows and columns that hold every `valid` pixel (:func:`_valid_box`).
    box_fill_variance : ndarray or None
        The background fill pixels' variance (:data:`FILL_UNCERTAINTY_PX`) over `box`, if
        any.
    """

    box_variances: dict
    valid: np.ndarray
    box: tuple
    box_fill_variance: np.ndarray | None = None
    _total: np.ndarray | None = field(default=None, init=False, repr=False, compare=False)

    @property
    def sources(self) -> tuple[str, ...]:
        """The sources included, in :data:`SOURCES` order."""
        return tuple(source for source in SOURCES if source in self.box_variances)

    @cached_property
    def variances(self) -> dict:
        """Source name -> variance map (H, W), px², finite where `valid`, 0 elsewhere."""
        return {source: self._full(variance) for source, variance in self.box_variances.items()}

    @cached_property
    def fill_variance(self) -> np.ndarray | None:
        """The background fill's variance map (H, W), or None without a fill."""
        return None if self.box_fill_variance is None else self._full(self.box_fill_variance)

    def total(self) -> np.ndarray:
        """u (H, W) float32, px: the root of the summed variances, +inf where not `valid`
        (computed once; read-only)."""
        if self._total is None:
            valid = self.valid[self.box]
            summed = np.zeros(valid.shape)
            for variance in (*self.box_variances.values(), self.box_fill_variance):
                if variance is not None:
                    summed += variance
            inner = np.sqrt(summed, dtype=np.float32)
            inner[~valid] = np.inf
            total = np.full(self.valid.shape, np.inf, dtype=np.float32)
            total[self.box] = inner
            total.flags.writeable = False
            self._total = total
        return self._total

    def shares(self) -> dict:
        """Each source's share of the variance summed over the valid pixels (the fill's
        under ``"background_fill"``); empty without valid pixels."""
        valid = self.valid[self.box]
        totals = {source: float(variance[valid].sum())
                  for source, variance in self.box_variances.items()}
        if self.box_fill_variance is not None:
            totals["background_fill"] = float(self.box_fill_variance[valid].sum())
        grand = sum(totals.values())
        return {source: value / grand for source, value in totals.items()} if grand else {}

    def _full(self, in_box) -> np.ndarray:
        full = np.zeros(self.valid.shape)
        full[self.box] = in_box
        return full


def _valid_box(valid) -> tuple:
    """``(rows, columns)`` slices of the smallest box holding every True pixel of `valid`
    (H, W); empty slices when it has none.

    Examples
    --------
    >>> _valid_box(np.array([[False, False, False], [False, True, True]]))
    (slice(1, 2, None), slice(1, 3, None))
    """
    if not valid.any():
        return slice(0, 0), slice(0, 0)
    (first_row, end_row), (first_column, end_column) = _extent(valid)
    return slice(first_row, end_row), slice(first_column, end_column)


def uncertainty_summary(u: np.ndarray, sources) -> dict:
    """The manifest's ``uncertainty`` entry of a scene: median and p95 of u (px) over its
    valid pixels (None without any), and the sources.

    Examples
    --------
    >>> uncertainty_summary(np.array([0.01, 0.02, 0.03, np.inf]), ["sensor1_noise"])
    {'median_px': 0.02, 'p95_px': 0.029, 'sources': ['sensor1_noise']}
    """
    finite = u[np.isfinite(u)]
    if finite.size == 0:
        return {"median_px": None, "p95_px": None, "sources": list(sources)}
    return {"median_px": round(float(np.median(finite)), 6),
            "p95_px": round(float(np.percentile(finite, 95)), 6), "sources": list(sources)}


# --- per point: sensor1 noise and curvature ------------------------------------------------

@dataclass
class PointTerms:
    """The per-point sources of the left view, projected like its disparity.

    Attributes
    ----------
    sensor1_variance : ndarray (H, W)
        ``Σ wᵢ² σ_d,i²`` (px²) of :func:`sensor1_point_variances`.
    interpolation_bound : ndarray (H, W)
        :func:`interpolation_point_bounds` interpolated (px).
    outlier_deviation : ndarray (H, W)
        ``Σ wᵢ |rᵢ|`` (px) of :func:`outlier_point_deviations`.
    sensor1_sensitivity : ndarray (H, W) or None
        ``Σ wᵢ s_i`` (px/mm) of :func:`sensor1_point_sensitivity`: a shift of every point
        by 1 mm along its ray moves the pixel's disparity by this much (with the
        ``sensor1_bias`` source only).
    raster_step_px : float
        The points' median raster spacing in the image (px, :func:`raster_step_px`).
    """

    sensor1_variance: np.ndarray
    interpolation_bound: np.ndarray
    outlier_deviation: np.ndarray
    sensor1_sensitivity: np.ndarray | None = None
    raster_step_px: float = 1.0


def rasterise_with_point_terms(positions, disparity, raster_index, points_gt, points_s_rect,
                               T_gt_to_s_rect, calib, shape, params: AnnotateParams, surfaces,
                               model: UncertaintyModel | None):
    """The left view's TMRP (:func:`~transpec3d.annotate.rasterise.rasterise_points`) and,
    with a `model`, its :class:`PointTerms` from the same candidates.

    Parameters
    ----------
    positions, disparity, raster_index : ndarray (N, 2), (N,), (N, 2)
        The left view's points as ``rasterise_points`` takes them.
    points_gt, points_s_rect : ndarray (N, 3)
        The same points in the gt and s_rect frames (mm).
    T_gt_to_s_rect : ndarray (4, 4)
    calib : StereoCalibration
    shape, params, surfaces
        As ``rasterise_points`` takes them.
    model : UncertaintyModel or None
        None: no uncertainty (the terms are None).

    Returns
    -------
    disparity0 : ndarray (H, W) float64
    terms : PointTerms or None
    """
    if model is None:
        return rasterise_points(positions, disparity, raster_index, shape, params,
                                surfaces), None
    sensitivity = sensor1_point_sensitivity(points_gt, points_s_rect, T_gt_to_s_rect, calib,
                                            cloud_disparity_slope(disparity, positions,
                                                                  raster_index))
    variances = (model.sensor1_noise_mm * sensitivity) ** 2
    bounds = interpolation_point_bounds(disparity, raster_index, variances)
    noisiest = max([1.0, *(m.noise_factor for m in model.materials.values())])
    outliers = outlier_point_deviations(disparity, raster_index, variances * noisiest**2)
    rows = [bounds, outliers]
    with_bias = "sensor1_bias" in model.sources
    if with_bias:
        rows.append(sensitivity)
    disparity0, extra, variance = rasterise_points(
        positions, disparity, raster_index, shape, params, surfaces,
        extra_values=np.stack(rows), point_variances=variances)
    return disparity0, PointTerms(variance, extra[0], extra[1], extra[2] if with_bias else None,
                                  raster_step_px(positions, raster_index))


def raster_step_px(positions, raster_index) -> float:
    """The median image distance (px) between points that are raster neighbours along rx
    and next to each other in the arrays (sensor1's clouds come row by row); 1 without any.

    Examples
    --------
    >>> rx, ry = (v.ravel() for v in np.meshgrid(np.arange(4), np.arange(3)))
    >>> raster_step_px(np.column_stack([1.5 * rx, 2.0 * ry]), np.column_stack([rx, ry]))
    1.5
    """
    index = np.asarray(raster_index)
    neighbours = (np.diff(index[:, 0]) == 1) & (np.diff(index[:, 1]) == 0)
    if not neighbours.any():
        return 1.0
    steps = np.diff(np.asarray(positions, dtype=float), axis=0)[neighbours]
    return float(np.median(np.hypot(steps[:, 0], steps[:, 1])))


def sensor1_point_variances(points_gt, points_s_rect, T_gt_to_s_rect, calib, sigma_mm: float,
                            image_slope=None) -> np.ndarray:
    """Disparity variance (px², (N,)) of each point from sensor1's noise along its ray, at a
    fixed pixel of the left view.

    Parameters
    ----------
    points_gt, points_s_rect : ndarray (N, 3)
        The points in the gt frame (sensor1's camera) and in sensor2's rectified left
        frame (mm).
    T_gt_to_s_rect : ndarray (4, 4)
        The scene's transform between them.
    calib : StereoCalibration
        sensor2 (rectified focal length f px, baseline B mm).
    sigma_mm : float
        σ along sensor1's ray (mm).
    image_slope : ndarray (N, 2), optional
        The surface's disparity slope ``∇d`` (px per px) in the left image at each point
        (:func:`cloud_disparity_slope`): the error at a fixed pixel is the point's disparity
        change less ``∇d`` times its image shift. Without it the shift is ignored (exact for
        a surface facing sensor2, or a ray through sensor2's centre).

    Examples
    --------
    A point 500 mm straight ahead of both sensors, f = 1000 px, B = 100 mm: σ_d = f B / Z² σ
    = 0.4 px/mm · σ:

    >>> from types import SimpleNamespace
    >>> calib = SimpleNamespace(focal=1000.0, baseline=100.0)
    >>> point = np.array([[0.0, 0.0, 500.0]])
    >>> float(np.sqrt(sensor1_point_variances(point, point, np.eye(4), calib, 0.05)[0]))
    0.02
    """
    return (sigma_mm * sensor1_point_sensitivity(points_gt, points_s_rect, T_gt_to_s_rect,
                                                 calib, image_slope)) ** 2


def sensor1_point_sensitivity(points_gt, points_s_rect, T_gt_to_s_rect, calib,
                              image_slope=None) -> np.ndarray:
    """The change (px per mm, (N,), signed) of the left view's disparity at a fixed pixel
    when each point moves 1 mm deeper along sensor1's ray (the arguments of
    :func:`sensor1_point_variances`, which squares it times σ).

    Examples
    --------
    A point 500 mm straight ahead of both sensors, f = 1000 px, B = 100 mm: deeper means a
    smaller disparity, by f B / Z² = 0.4 px per mm:

    >>> from types import SimpleNamespace
    >>> calib = SimpleNamespace(focal=1000.0, baseline=100.0)
    >>> point = np.array([[0.0, 0.0, 500.0]])
    >>> sensor1_point_sensitivity(point, point, np.eye(4), calib).tolist()
    [-0.4]
    """
    points_gt = np.asarray(points_gt, dtype=float)
    rays = rotate_vectors(T_gt_to_s_rect,
                          points_gt / np.linalg.norm(points_gt, axis=1, keepdims=True))
    x, y, depth = np.asarray(points_s_rect, dtype=float).T
    focal = calib.focal
    # per mm along the ray: d = f B / Z - doffs, x_l = f X / Z + cx, y = f Y / Z + cy
    change = -focal * calib.baseline * rays[:, 2] / depth**2
    if image_slope is not None:
        shift_x = focal * (rays[:, 0] * depth - x * rays[:, 2]) / depth**2
        shift_y = focal * (rays[:, 1] * depth - y * rays[:, 2]) / depth**2
        change -= image_slope[:, 0] * shift_x + image_slope[:, 1] * shift_y
    return change


def cloud_disparity_slope(disparity, positions, raster_index) -> np.ndarray:
    """The surface's disparity slope ``∇d = (∂d/∂x, ∂d/∂y)`` (px per px, (N, 2)) at each
    point, from its raster neighbours.

    Along each raster axis the step to the neighbour whose disparity differs less (a step
    to another surface on one side does not count); the two steps' image offsets and
    disparity changes give ``∇d``. 0 where a point lacks a neighbour on an axis or its
    steps are (nearly) parallel in the image.

    Parameters
    ----------
    disparity : ndarray (N,)
        The points' disparities (px).
    positions : ndarray (N, 2)
        Their left-image positions ``(x, y)`` (px).
    raster_index : ndarray (N, 2) int
        Their raster index ``(rx, ry)``, unique.

    Examples
    --------
    A plane d = 0.5 x + 0.25 y seen on a raster sheared in the image:

    >>> rx, ry = (v.ravel() for v in np.meshgrid(np.arange(4), np.arange(3)))
    >>> x, y = 2.0 * rx + ry, 3.0 * ry
    >>> slope = cloud_disparity_slope(0.5 * x + 0.25 * y, np.column_stack([x, y]),
    ...                               np.column_stack([rx, ry]))
    >>> np.round(slope[5], 12).tolist()
    [0.5, 0.25]
    """
    if len(raster_index) == 0:
        return np.zeros((0, 2))
    grids, rows, columns = _raster_grids(np.column_stack([positions, disparity]).T,
                                         raster_index)
    steps = [_gentler_step(grids, axis)[:, rows, columns] for axis in (2, 1)]  # rx, ry
    (dx_a, dy_a, dd_a), (dx_b, dy_b, dd_b) = steps
    determinant = dx_a * dy_b - dy_a * dx_b
    usable = np.isfinite(determinant) & (np.abs(determinant) > 1e-9)
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = np.column_stack([(dd_a * dy_b - dy_a * dd_b) / determinant,
                                 (dx_a * dd_b - dd_a * dx_b) / determinant])
    return np.where(usable[:, None], slope, 0.0)


def _gentler_step(grids, axis):
    """Per raster point, ``(Δx, Δy, Δd)`` (3, RH, RW) to its neighbour along `axis` (1: ry,
    2: rx) forward or backward, whichever changes d less; NaN where it has neither."""
    forward = np.full(grids.shape, np.nan)
    backward = np.full(grids.shape, np.nan)
    step = np.diff(grids, axis=axis)
    ahead = [slice(None)] * 3
    behind = [slice(None)] * 3
    ahead[axis], behind[axis] = slice(1, None), slice(None, -1)
    forward[tuple(behind)] = step
    backward[tuple(ahead)] = step
    use_backward = ~(np.abs(forward[2]) <= np.abs(backward[2])) & np.isfinite(backward[2])
    return np.where(use_backward, backward, forward)


def interpolation_point_bounds(disparity, raster_index, point_variances) -> np.ndarray:
    """Per point, the interpolation error bound ``(c_x + c_y) / 8`` (px, (N,)).

    ``c`` is along each raster axis the largest |second difference| of the disparities
    among the three raster triples centred on the point and its two neighbours that span no
    step (at most :data:`EDGE_JUMP_PX` per raster step²), the smallest where all three do
    (missing points: no triple; none at all: 0), less the noise's share ``6 σ_d²`` in
    quadrature:
    over two raster steps (divided by 4), capped at the one-step value plus
    ``3 √6 σ_d``, and over one step where there is no two-step triple.

    Parameters
    ----------
    disparity : ndarray (N,)
        The points' disparities (px).
    raster_index : ndarray (N, 2) int
        Their raster index ``(rx, ry)``, unique.
    point_variances : ndarray (N,)
        Their disparity noise variance (px²).

    Examples
    --------
    A parabola d = 0.5 rx² along one raster row (second difference 1 everywhere): 1/8.

    >>> rx = np.arange(6)
    >>> index = np.column_stack([np.tile(rx, 2), np.repeat([0, 1], 6)])
    >>> interpolation_point_bounds(0.5 * index[:, 0] ** 2.0, index, np.zeros(12))[:6].tolist()
    [0.125, 0.125, 0.125, 0.125, 0.125, 0.125]
    """
    if len(raster_index) == 0:
        return np.zeros(0)
    (grid, noise), rows, columns = _raster_grids(np.stack([disparity, point_variances]),
                                                 raster_index)
    noise = np.nan_to_num(noise, nan=0.0)
    bound = np.zeros(len(rows))
    for axis in (0, 1):
        curvature = _point_curvature(grid, noise, axis)
        bound += curvature[rows, columns]
    return bound / _INTERPOLATION_DIVISOR


def outlier_point_deviations(disparity, raster_index, point_variances) -> np.ndarray:
    """Per point, its offset r (px, (N,)) from the surface its raster neighbours give, where
    it is an outlier (see the module's ``sensor1_outliers``), else 0.

    Parameters
    ----------
    disparity : ndarray (N,)
        The points' disparities (px).
    raster_index : ndarray (N, 2) int
        Their raster index ``(rx, ry)``, unique.
    point_variances : ndarray (N,)
        Their disparity noise variance (px²), of the noisiest material.

    Examples
    --------
    A flat raster with one point 1 px off; noise σ_d = 0.01 px:

    >>> rx, ry = (v.ravel() for v in np.meshgrid(np.arange(5), np.arange(5)))
    >>> d = np.where((rx == 2) & (ry == 2), 11.0, 10.0)
    >>> r = outlier_point_deviations(d, np.column_stack([rx, ry]), np.full(25, 1e-4))
    >>> float(r[12]), float(np.delete(r, 12).max())
    (1.0, 0.0)
    """
    if len(raster_index) == 0:
        return np.zeros(0)
    grid, rows, columns = _raster_grids(disparity, raster_index, border=1)
    rows, columns = rows - 1, columns - 1
    height, width = grid.shape[0] - 2, grid.shape[1] - 2
    here = grid[1:-1, 1:-1]

    def neighbour(dy, dx):  # the grid shifted by (dy, dx), as a view
        return grid[1 + dy:1 + dy + height, 1 + dx:1 + dx + width]

    count = np.zeros((height, width), np.int8)
    nearest = np.full((height, width), np.inf)
    midpoints = np.full((height, width), np.inf)
    with np.errstate(invalid="ignore"):
        for dy, dx in ((0, 1), (1, 0), (1, 1), (1, -1)):  # the four opposite pairs
            ahead, behind = neighbour(dy, dx), neighbour(-dy, -dx)
            for side in (ahead, behind):
                count += np.isfinite(side)
                np.fmin(nearest, np.abs(side - here), out=nearest)
            np.fmin(midpoints, np.abs(0.5 * (ahead + behind) - here), out=midpoints)
    # a point with fewer than three neighbours has too few to be judged by
    enough = count[rows, columns] >= 3
    nearest, midpoints = nearest[rows, columns], midpoints[rows, columns]
    sigma = np.sqrt(point_variances)
    outlier = (enough & (nearest > OUTLIER_SIGMAS * np.sqrt(_DIFFERENCE_VARIANCE) * sigma)
               & np.isfinite(midpoints)
               & (midpoints > OUTLIER_SIGMAS * np.sqrt(_MIDPOINT_VARIANCE) * sigma))
    return np.where(outlier, midpoints, 0.0)


def _raster_grids(values, raster_index, border: int = 0):
    """The points' values on their raster, NaN where it has no point.

    `values` is (N,) or (K, N); returns the grids (RH + 2·border, RW + 2·border) or
    (K, ...), the raster's bounding box with `border` empty cells around it, and each
    point's row and column in them."""
    index = np.asarray(raster_index, dtype=np.int64)
    index = index - index.min(axis=0) + border
    columns, rows = index[:, 0], index[:, 1]
    values = np.asarray(values, dtype=float)
    grids = np.full((*values.shape[:-1], rows.max() + 1 + border, columns.max() + 1 + border),
                    np.nan)
    grids[..., rows, columns] = values
    return grids, rows, columns


def _point_curvature(grid, noise, axis):
    """|Δ²| per raster step² along `axis` of the grid (NaN: no point), de-noised (0 where
    none): over two raster steps where the point has such triples, capped at the one-step
    value plus :data:`_CURVATURE_CAP_SIGMAS` times its noise; else over one step."""
    moved = np.moveaxis(grid, axis, 1)
    noise_6 = 6.0 * np.moveaxis(noise, axis, 1)
    one_step = _second_difference_beside(moved, noise_6, 1)
    two_steps = _second_difference_beside(moved, noise_6, 2)
    # in place, the cap first: min(two steps, cap), one step where there are no two
    curvature = np.sqrt(noise_6, out=noise_6)
    curvature *= _CURVATURE_CAP_SIGMAS
    curvature += one_step
    np.fmin(two_steps, curvature, out=curvature)
    np.copyto(curvature, one_step, where=np.isnan(two_steps))
    return np.moveaxis(np.nan_to_num(curvature, nan=0.0, copy=False), 1, axis)


def _second_difference_beside(moved, noise_6, spacing):
    """``|d(i + k) - 2 d(i) + d(i - k)| / k²`` along axis 1 (k = `spacing` raster steps),
    its noise `noise_6` (``6 σ²``) removed in quadrature: of the triples centred on each
    point and its two neighbours the largest that spans no step (at most
    :data:`EDGE_JUMP_PX` / k²), the smallest where all do (NaN where none)."""
    k = spacing
    second = np.full_like(moved, np.nan)  # in `moved`'s memory order, as the ones below
    inner = second[:, k:-k]  # in place: the NaN of a missing point carries through
    np.multiply(moved[:, k:-k], -2.0, out=inner)
    inner += moved[:, 2 * k:]
    inner += moved[:, :-2 * k]
    np.square(inner, out=inner)
    inner -= noise_6[:, k:-k]
    np.maximum(inner, 0.0, out=inner)
    np.sqrt(inner, out=inner)
    if k > 1:
        inner /= k**2
    smallest = second.copy(order="K")
    np.fmin(smallest[:, 1:], second[:, :-1], out=smallest[:, 1:])
    np.fmin(smallest[:, :-1], second[:, 1:], out=smallest[:, :-1])
    # NaN: no triple, or one over a step (a NaN compares False)
    smooth = np.where(second <= EDGE_JUMP_PX / k**2, second, np.nan)
    largest = smooth.copy(order="K")
    np.fmax(largest[:, 1:], smooth[:, :-1], out=largest[:, 1:])
    np.fmax(largest[:, :-1], smooth[:, 1:], out=largest[:, :-1])
    np.copyto(largest, smallest, where=np.isnan(largest))
    return largest


# --- per pixel: the fields of the table angle and the calibration --------------------------

def scene_uncertainty(disparity0, terms: PointTerms, fill0, rig: Rig, table_angle_deg: float,
                      model: UncertaintyModel, stride: int = FIELD_STRIDE_PX, *,
                      materials0=None) -> UncertaintyComponents:
    """Every source's variance map of one scene's left ground truth.

    Parameters
    ----------
    disparity0 : ndarray (H, W)
        The left ground truth (px), NaN without.
    terms : PointTerms
        From :func:`rasterise_with_point_terms` (before the occluder mask and the fill);
        its maps, over the valid pixels' box, become the per-point sources' variances.
    fill0 : ndarray (H, W) bool or None
        The background fill's pixels.
    rig : Rig
        The nominal (calibrated) rig the ground truth was made with.
    table_angle_deg : float
    model : UncertaintyModel
    stride : int
        The fields' sampling step (px).
    materials0 : ndarray (H, W) uint8, optional
        The left view's material mask, for sensor1's figures per material
        (:meth:`UncertaintyModel.material_maps`).

    Returns
    -------
    UncertaintyComponents
    """
    valid = np.isfinite(disparity0)
    # every map is 0 off the valid pixels: only their box is computed
    box = _valid_box(valid)
    valid_in_box = valid[box]
    filled = (np.zeros(valid_in_box.shape, bool) if fill0 is None
              else fill0[box] & valid_in_box)
    sensor1 = valid_in_box & ~filled

    def on_sensor1(term):
        """`term` (H, W) over the box where sensor1 gave the ground truth, 0 elsewhere."""
        return np.where(sensor1, term[box], 0.0)  # the terms are finite there

    noise = on_sensor1(terms.sensor1_variance)
    variances = {"sensor1_noise": noise}
    if model.materials:
        factor, bias = model.material_maps(None if materials0 is None else materials0[box],
                                           sensor1.shape)
        noise *= np.square(factor, out=factor)
        if terms.sensor1_sensitivity is not None:
            sensitivity = on_sensor1(terms.sensor1_sensitivity)
            sensitivity *= bias
            variances["sensor1_bias"] = np.square(sensitivity, out=sensitivity)
    outliers = on_sensor1(terms.outlier_deviation)
    variances["sensor1_outliers"] = np.square(outliers, out=outliers)
    interpolation = on_sensor1(terms.interpolation_bound)
    variances["interpolation"] = np.square(interpolation, out=interpolation)
    edge = _occlusion_edge_bounds_in(disparity0, EDGE_RADIUS_STEPS * terms.raster_step_px,
                                     box)
    np.copyto(edge, 0.0, where=~sensor1)
    variances["occlusion_edge"] = np.square(edge, out=edge)
    variances.update(_field_variances(disparity0, valid, box, rig, table_angle_deg, model,
                                      stride))
    fill_variance = np.where(filled, FILL_UNCERTAINTY_PX**2, 0.0) if filled.any() else None
    return UncertaintyComponents(variances, valid, box, fill_variance)


def occlusion_edge_bounds(disparity0, radius_px: float) -> np.ndarray:
    """Per pixel, how far (px) a nearer surface within `radius_px` exceeds the pixel's own
    surface continued linearly, where by more than :data:`EDGE_JUMP_PX`; else 0 (H, W).

    Along each of the eight directions e and at each step k = 1 ... ⌈radius⌉ the excess is
    ``d(p + k e) - d(p) - k (d(p) - d(p - e))``, the slope taken as 0 without the pixel
    behind or where that pixel is itself another, nearer surface; NaN pixels have no
    surface.

    Examples
    --------
    A surface at d = 10 ending at x = 3 in front of a slope d = 2 + 0.5 (x - 4): the two far
    pixels next to the step get the jump beyond the slope's continuation.

    >>> d = np.array([[10.0, 10.0, 10.0, 10.0, 2.0, 2.5, 3.0, 3.5]])
    >>> occlusion_edge_bounds(d, 2.0)[0].tolist()
    [0.0, 0.0, 0.0, 0.0, 9.0, 8.5, 0.0, 0.0]
    """
    box = _valid_box(np.isfinite(disparity0))
    bound = np.zeros(disparity0.shape)
    bound[box] = _occlusion_edge_bounds_in(disparity0, radius_px, box)
    return bound


def _occlusion_edge_bounds_in(disparity0, radius_px: float, box) -> np.ndarray:
    """:func:`occlusion_edge_bounds` over `box` (the finite pixels' :func:`_valid_box`;
    outside it there is no surface to bound)."""
    rows, columns = box
    found = np.zeros((rows.stop - rows.start, columns.stop - columns.start))
    steps = int(np.ceil(radius_px))
    if steps < 1 or found.size == 0:
        return found
    height, width = disparity0.shape
    pad = steps + 1
    # the box and the steps around it, NaN beyond the image
    top, left = max(rows.start - pad, 0), max(columns.start - pad, 0)
    bottom, right = min(rows.stop + pad, height), min(columns.stop + pad, width)
    around = np.pad(np.asarray(disparity0[top:bottom, left:right], dtype=float),
                    ((pad - (rows.start - top), pad - (bottom - rows.stop)),
                     (pad - (columns.start - left), pad - (right - columns.stop))),
                    constant_values=np.nan)
    box_height, box_width = found.shape
    here = around[pad:pad + box_height, pad:pad + box_width]

    def shifted(dy, dx):
        return around[pad + dy:pad + dy + box_height, pad + dx:pad + dx + box_width]

    excess = np.empty_like(found)
    with np.errstate(invalid="ignore"):
        for dy, dx in ((0, 1), (1, 0), (1, 1), (1, -1), (0, -1), (-1, 0), (-1, -1), (-1, 1)):
            behind = shifted(-dy, -dx)
            slope = here - behind
            np.copyto(slope, 0.0, where=~(slope >= -EDGE_JUMP_PX))  # none, or another surface
            for k in range(1, steps + 1):
                np.subtract(shifted(k * dy, k * dx), here, out=excess)
                excess -= k * slope
                # found >= 0: only excesses above the jump can raise it
                np.fmax(found, excess, out=found, where=excess > EDGE_JUMP_PX)
    return found


def _field_variances(disparity0, valid, box, rig, table_angle_deg, model, stride) -> dict:
    """The table-angle and calibration variance maps (those the model includes) over `box`
    (:func:`_valid_box`)."""
    wanted = [source for source in ("table_angle", "calibration") if source in model.sources]
    if not wanted or not valid[box].any():
        return {source: np.zeros(valid[box].shape) for source in wanted}
    # the same for the nodes and for the pixels without a node around them
    pose = rig.at_table_angle(table_angle_deg)
    chains = (_calibration_chains(rig, pose, model.samples)
              if "calibration" in wanted else None)

    def variances_at(rows, columns):
        if len(rows) == 0:
            return np.zeros((len(wanted), 0))
        x, y, d = columns.astype(float), rows.astype(float), disparity0[rows, columns]
        points_gt = _back_projected(x, y, d, rig.sensor2, pose)
        slope = _disparity_gradient(disparity0, rows, columns)
        out = []
        if "table_angle" in wanted:
            out.append(_table_angle_variance(points_gt, slope, rig, table_angle_deg,
                                             model.table_angle_sigma_deg))
        if "calibration" in wanted:
            out.append(_calibration_variance(points_gt, slope, rig.sensor2, chains))
        return np.stack(out)

    # The standard deviations are interpolated: smooth fields of errors nearly linear
    # over a stride, which their squares are not.
    deviations = _sampled_fields(valid, box, lambda rows, columns: np.sqrt(
        variances_at(rows, columns)), stride)
    return dict(zip(wanted, np.square(deviations, out=deviations), strict=True))


def _sampled_fields(valid, box, evaluate, stride):
    """Fields evaluated by ``evaluate(rows, columns) -> (K, M)`` on every `stride`-th valid
    pixel and interpolated bilinearly (over the valid nodes) to all valid pixels; a pixel
    without a valid node around it is evaluated itself. Returns (K, ...) over `box` (the
    valid pixels' box, which has some), 0 off `valid`."""
    height, width = valid.shape
    if min(height, width) < 2:  # no cells to interpolate in
        rows, columns = np.nonzero(valid)
        values = evaluate(rows, columns)
        fields = np.zeros((len(values), height, width))
        fields[:, rows, columns] = values
        return fields[(slice(None), *box)]
    # Separable: interpolated between the node rows, then between the node columns (over
    # the nodes around the box: every valid node is among them); the valid nodes' weights
    # and their weighted values alike.
    rows, columns = np.arange(height)[box[0]], np.arange(width)[box[1]]
    first_row, first_column = int(rows[0]), int(columns[0])
    between_rows, node_rows = _between_nodes(rows, _nodes(height, stride))
    between_columns, node_columns = _between_nodes(columns, _nodes(width, stride))

    def interpolated(on_nodes):  # (..., node rows, node columns) -> (..., rows, columns)
        return between_columns(between_rows(on_nodes, -2), -1)

    grid_rows, grid_columns = np.meshgrid(node_rows, node_columns, indexing="ij")
    node_valid = valid[grid_rows, grid_columns]
    weights = interpolated(node_valid.astype(float))
    box_valid = valid[box]
    lonely_rows, lonely_columns = np.nonzero(box_valid & (weights <= 1e-12))
    # the nodes and the pixels without a node around them in one evaluation
    node_count = np.count_nonzero(node_valid)
    values = evaluate(np.concatenate([grid_rows[node_valid], lonely_rows + first_row]),
                      np.concatenate([grid_columns[node_valid],
                                      lonely_columns + first_column]))
    nodes = np.zeros((len(values), *grid_rows.shape))
    nodes[:, node_valid] = values[:, :node_count]
    weighted = interpolated(nodes)
    fields = np.zeros(weighted.shape)
    with np.errstate(invalid="ignore", divide="ignore"):  # where no node weighs: not used
        np.divide(weighted, weights, out=fields, where=box_valid & (weights > 1e-12))
    fields[:, lonely_rows, lonely_columns] = values[:, node_count:]
    return fields


def _between_nodes(positions, nodes):
    """Linear interpolation at ascending `positions` (P,) between the two of the ascending
    `nodes` (N >= 2) around each (the last two beyond them): ``interpolate(values, axis)``
    of values (n along `axis`) at the n nodes it needs (those from the first position's
    cell to the last's), and those nodes."""
    cell = np.minimum(np.searchsorted(nodes, positions, side="right") - 1, len(nodes) - 2)
    fraction = (positions - nodes[cell]) / (nodes[cell + 1] - nodes[cell])
    first, end = int(cell[0]), int(cell[-1]) + 2
    cell -= first

    def interpolate(values, axis):
        shape = [1] * values.ndim
        shape[axis] = -1
        after = fraction.reshape(shape)
        return (np.take(values, cell, axis=axis) * (1.0 - after)
                + np.take(values, cell + 1, axis=axis) * after)

    return interpolate, nodes[first:end]


def _extent(mask):
    """``((first_row, end_row), (first_column, end_column))`` of the True pixels of `mask`
    (H, W), which has some."""
    extent = []
    for axis in (1, 0):
        indices = np.flatnonzero(mask.any(axis=axis))
        extent.append((int(indices[0]), int(indices[-1]) + 1))
    return tuple(extent)


def _nodes(size, stride):
    """Every `stride`-th index of ``range(size)`` and the last one."""
    nodes = np.arange(0, size, stride)
    return nodes if nodes[-1] == size - 1 else np.append(nodes, size - 1)


def _disparity_gradient(disparity0, rows, columns) -> np.ndarray:
    """``(∂d/∂x, ∂d/∂y)`` (2, M) of the ground truth at pixels ``(rows, columns)``: per axis
    the one-sided difference of smaller magnitude (a step to another surface on one side
    does not count), the other where one neighbour has none, 0 where neither has."""
    height, width = disparity0.shape
    here = disparity0[rows, columns]
    gradient = np.zeros((2, len(rows)))
    for axis, (step_rows, step_columns) in enumerate(((0, 1), (1, 0))):
        sides = []
        for sign in (1, -1):
            neighbour_rows = rows + sign * step_rows
            neighbour_columns = columns + sign * step_columns
            inside = ((neighbour_rows >= 0) & (neighbour_rows < height)
                      & (neighbour_columns >= 0) & (neighbour_columns < width))
            difference = np.full(len(rows), np.nan)
            difference[inside] = sign * (disparity0[neighbour_rows[inside],
                                                    neighbour_columns[inside]] - here[inside])
            sides.append(difference)
        forward, backward = sides
        smaller = np.where(np.abs(forward) <= np.abs(backward), forward, backward)
        either = np.where(np.isnan(forward), backward, forward)
        gradient[axis] = np.nan_to_num(np.where(np.isnan(smaller), either, smaller), nan=0.0)
    return gradient


def _back_projected(x, y, d, calib, pose) -> np.ndarray:
    """The gt-frame points (M, 3, mm) that pixels ``(x, y)`` of disparity `d` show (sensor2
    `calib`, the scene's :class:`~transpec3d.rig.chain.TablePose`)."""
    P1 = np.asarray(calib.P1, dtype=float)
    depth = calib.focal * calib.baseline / (d + calib.doffs)
    points = np.column_stack([(x - P1[0, 2]) * depth / P1[0, 0],
                              (y - P1[1, 2]) * depth / P1[1, 1], depth])
    return apply_transform(pose.T_s_rect_to_gt, points)


def _fixed_pixel_errors(seen, reference, slope) -> np.ndarray:
    """``(d - d_0) - ∇d · (x - x_0, y - y_0)`` of points `seen` ``(x, y, d)`` against
    `reference`, with the image's disparity slope `slope` (2, M)."""
    return ((seen[2] - reference[2]) - slope[0] * (seen[0] - reference[0])
            - slope[1] * (seen[1] - reference[1]))


def _table_angle_variance(points_gt, slope, rig, table_angle_deg, sigma_deg) -> np.ndarray:
    """``2 (σ_α e / 2h)²`` per point (M,): the fixed-pixel error of the scene's turn, whose
    two stops (sensor1's scan at 0, sensor2's view at the scene's angle) each miss by σ_α."""
    seen = []
    for angle in (table_angle_deg + _TABLE_STEP_DEG, table_angle_deg - _TABLE_STEP_DEG):
        projection = project_to_rectified(
            apply_transform(rig.at_table_angle(angle).T_gt_to_s_rect, points_gt), rig.sensor2)
        seen.append((projection.x_left, projection.y, projection.disparity))
    error = _fixed_pixel_errors(seen[0], seen[1], slope) / (2.0 * _TABLE_STEP_DEG)
    return np.nan_to_num(2.0 * (sigma_deg * error) ** 2, nan=0.0)


@dataclass(frozen=True)
class _Cameras:
    """Raw stereo cameras stacked (C of them): ``K1``, ``K2`` (C, 3, 3), ``D1``, ``D2``
    (C, 14: OpenCV's coefficients, zeros appended), ``R`` (C, 3, 3), ``T`` (C, 3)."""

    K1: np.ndarray
    D1: np.ndarray
    K2: np.ndarray
    D2: np.ndarray
    R: np.ndarray
    T: np.ndarray

    @classmethod
    def of(cls, raw_cameras) -> _Cameras:
        """The stack of ``(K1, D1, K2, D2, R, T)`` tuples."""
        raw_cameras = list(raw_cameras)

        def stacked(index, shape):
            return np.array([np.asarray(cameras[index], float).reshape(shape)
                             for cameras in raw_cameras])

        def distortions(index):
            padded = np.zeros((len(raw_cameras), _DISTORTION_COEFFICIENTS))
            for row, cameras in zip(padded, raw_cameras, strict=True):
                coefficients = np.ravel(cameras[index])
                row[:len(coefficients)] = coefficients
            return padded

        return cls(stacked(0, (3, 3)), distortions(1), stacked(2, (3, 3)), distortions(3),
                   stacked(4, (3, 3)), stacked(5, 3))

    def __add__(self, other: _Cameras) -> _Cameras:
        """These cameras, then `other`'s."""
        return _Cameras(*(np.concatenate([getattr(self, name), getattr(other, name)])
                          for name in ("K1", "D1", "K2", "D2", "R", "T")))


@dataclass(frozen=True)
class _SampleStacks:
    """What of the samples does not depend on the scene, stacked (S samples): their raw
    cameras, axes (points and directions (S, 3), wcs), ``T_wcs_to_s`` and ``T_gt_to_wcs``
    (S, 4, 4)."""

    cameras: _Cameras
    axis_points: np.ndarray
    axis_directions: np.ndarray
    T_wcs_to_s: np.ndarray
    T_gt_to_wcs: np.ndarray


@lru_cache(maxsize=2)
def _stacked_samples(samples: tuple) -> _SampleStacks:
    """The :class:`_SampleStacks` of a rig's samples, made once for all its scenes."""
    return _SampleStacks(_Cameras.of(sample.sensor2_raw for sample in samples),
                         np.array([sample.axis.point for sample in samples], float),
                         np.array([sample.axis.direction for sample in samples], float),
                         np.array([sample.T_wcs_to_s for sample in samples], float),
                         np.array([sample.T_gt_to_wcs for sample in samples], float))


@dataclass(frozen=True)
class _Chains:
    """The nominal rig's chain and raw cameras, then each sample's (C chains):
    ``rotation`` (C, 3, 3) and ``translation`` (C, 3) carry the gt frame into the raw left
    camera s at the scene's table angle."""

    rotation: np.ndarray
    translation: np.ndarray
    cameras: _Cameras


def _calibration_chains(rig, pose, samples) -> _Chains:
    """The :class:`_Chains` of the nominal rig and of each sample, at the table angle of
    `pose` (the nominal rig's :class:`~transpec3d.rig.chain.TablePose`)."""
    calib = rig.sensor2
    nominal = pose.T_gt_to_s
    stacks = _stacked_samples(tuple(samples))
    motions = np.array([table_motion(point, direction, pose.angle_deg) for point, direction
                        in zip(stacks.axis_points, stacks.axis_directions, strict=True)])
    # T_gt_to_s(α) = T_wcs_to_s · M(α) · T_gt_to_wcs, as RigSample.T_gt_to_s
    T_gt_to_s = np.concatenate([np.asarray(nominal, float)[None],
                                stacks.T_wcs_to_s @ motions @ stacks.T_gt_to_wcs])
    nominal_cameras = _Cameras.of([(calib.K1, calib.D1, calib.K2, calib.D2, calib.R,
                                    calib.T)])
    return _Chains(T_gt_to_s[:, :3, :3], T_gt_to_s[:, :3, 3], nominal_cameras + stacks.cameras)


def _calibration_variance(points_gt, slope, calib, chains: _Chains) -> np.ndarray:
    """Variance over the samples of the fixed-pixel error (M,) of seeing the points through
    each sample's chain and raw cameras (the nominal rig's first), rectified with the
    nominal rig `calib`."""
    x, y, d = _seen_through(chains, points_gt, calib)
    errors = _fixed_pixel_errors((x[1:], y[1:], d[1:]), (x[0], y[0], d[0]), slope)
    return np.nan_to_num(errors.var(axis=0), nan=0.0)


def _seen_through(chains: _Chains, points_gt, calib) -> np.ndarray:
    """``(x, y, d)`` (3, C, M) of the points (M, 3, gt frame) seen through each chain's
    transform and raw cameras, in the nominal rectified images (one rectification per
    camera for all chains: the nominal one is the same for all)."""
    cameras = chains.cameras
    points_s = points_gt @ chains.rotation.transpose(0, 2, 1) + chains.translation[:, None]
    raw_left = _distorted_pixels(points_s, cameras.K1, cameras.D1)
    raw_right = _distorted_pixels(points_s @ cameras.R.transpose(0, 2, 1) + cameras.T[:, None],
                                  cameras.K2, cameras.D2)
    left = _rectified(raw_left, calib.K1, calib.D1, calib.R1, calib.P1).reshape(
        raw_left.shape)
    right = _rectified(raw_right, calib.K2, calib.D2, calib.R2, calib.P2).reshape(
        raw_right.shape)
    return np.stack([left[..., 0], left[..., 1], left[..., 0] - right[..., 0]])


def _distorted_pixels(points, K, D) -> np.ndarray:
    """Raw pixels (C, M, 2) of points (C, M, 3) in C cameras' frames, each through its own
    camera matrix K (C, 3, 3) and OpenCV distortion D (C, 14): ``cv2.projectPoints``'s
    model and order of operations, for all cameras at once."""
    k = D[:, :, None]
    inverse_depth = 1.0 / points[..., 2]
    x, y = points[..., 0] * inverse_depth, points[..., 1] * inverse_depth
    r2 = x * x + y * y
    r4, xy2 = r2 * r2, 2.0 * x * y
    r6 = r4 * r2
    radial = 1.0 + k[:, 0] * r2 + k[:, 1] * r4 + k[:, 4] * r6
    inverse_rational = 1.0 / (1.0 + k[:, 5] * r2 + k[:, 6] * r4 + k[:, 7] * r6)
    x_distorted = (x * radial * inverse_rational + k[:, 2] * xy2
                   + k[:, 3] * (r2 + 2.0 * x * x) + k[:, 8] * r2 + k[:, 9] * r4)
    y_distorted = (y * radial * inverse_rational + k[:, 2] * (r2 + 2.0 * y * y)
                   + k[:, 3] * xy2 + k[:, 10] * r2 + k[:, 11] * r4)
    if np.any(D[:, 12:]):  # a tilted sensor
        tilt = _tilt_matrices(D[:, 12], D[:, 13])
        plane = (np.stack([x_distorted, y_distorted, np.ones_like(x)], axis=-1)
                 @ tilt.transpose(0, 2, 1))
        inverse_z = 1.0 / plane[..., 2]
        x_distorted, y_distorted = plane[..., 0] * inverse_z, plane[..., 1] * inverse_z
    return np.stack([x_distorted * K[:, 0, 0, None] + K[:, 0, 2, None],
                     y_distorted * K[:, 1, 1, None] + K[:, 1, 2, None]], axis=-1)


def _tilt_matrices(tau_x, tau_y) -> np.ndarray:
    """OpenCV's tilted-sensor projections (C, 3, 3) of the angles τx, τy (rad, (C,))."""
    cos_x, sin_x, cos_y, sin_y = np.cos(tau_x), np.sin(tau_x), np.cos(tau_y), np.sin(tau_y)
    zeros, ones = np.zeros_like(tau_x), np.ones_like(tau_x)
    about_x = np.stack([ones, zeros, zeros, zeros, cos_x, sin_x, zeros, -sin_x, cos_x],
                       axis=-1).reshape(-1, 3, 3)
    about_y = np.stack([cos_y, zeros, -sin_y, zeros, ones, zeros, sin_y, zeros, cos_y],
                       axis=-1).reshape(-1, 3, 3)
    rotation = about_y @ about_x
    projection = np.zeros_like(rotation)
    projection[:, 0, 0] = projection[:, 1, 1] = rotation[:, 2, 2]
    projection[:, 0, 2], projection[:, 1, 2] = -rotation[:, 0, 2], -rotation[:, 1, 2]
    projection[:, 2, 2] = 1.0
    return projection @ rotation


def _rectified(raw, K, D, R, P) -> np.ndarray:
    """Raw pixels (..., 2) -> rectified (N, 2), iterated to convergence."""
    return cv2.undistortPointsIter(np.ascontiguousarray(raw, dtype=np.float64).reshape(-1, 1, 2),
                                   *(np.asarray(value, dtype=float) for value in (K, D, R, P)),
                                   _UNDISTORT_CRITERIA).reshape(-1, 2)
