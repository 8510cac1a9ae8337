"""The ground truth's standard uncertainty u: hand-computed cases, the file and the manifest."""

import dataclasses
from types import SimpleNamespace

import cv2
import numpy as np
import pytest

from transpec3d.annotate.params import AnnotateParams
from transpec3d.annotate.scene import annotate_scene
from transpec3d.annotate.uncertainty import (
    DEFAULT_SENSOR1_NOISE_MM,
    FILL_UNCERTAINTY_PX,
    UncertaintyModel,
    _calibration_chains,
    _calibration_variance,
    _distorted_pixels,
    _sampled_fields,
    _valid_box,
    cloud_disparity_slope,
    interpolation_point_bounds,
    occlusion_edge_bounds,
    sensor1_point_sensitivity,
    sensor1_point_variances,
)
from transpec3d.capture import SceneInputs
from transpec3d.dataset.layout import UNCERTAINTY_FILE, read_manifest, scene_dir
from transpec3d.geometry.transform import apply_transform, make_transform, rotation_about_axis
from transpec3d.io.image import read_image
from transpec3d.io.pfm import read_pfm
from transpec3d.pipeline.annotate import annotate_capture
from transpec3d.pipeline.annotate_summary import uncertainty_notes
from transpec3d.raster.tmrp import tmrp
from transpec3d.dataset.materials import CODE_OF_KIND
from transpec3d.errors import InputError
from transpec3d.rig.model import (
    ReferenceSensor,
    Rig,
    RigSample,
    RigUncertainty,
    Sensor1Material,
    TurningAxis,
)
from transpec3d.rig.rigfile import load_rig, save_rig, sensor1_materials
from transpec3d.stereo.disparity import project_to_rectified
from transpec3d.stereo.rectify import rectify_calibration

import synthetic_capture as sc

F, B, Z = 100.0, 50.0, 400.0  # the wall: f px, base mm, depth mm -> d = f B / Z = 12.5 px
SLOPE = F * B / Z**2  # |∂d/∂Z| px/mm


def _wall_rig(uncertainty=None, sensor1_noise=None):
    K = np.array([[F, 0, 39.5], [0, F, 29.5], [0, 0, 1]])
    calib = rectify_calibration(K, np.zeros(5), K, np.zeros(5), np.eye(3), [-B, 0, 0], (80, 60))
    sensor1 = (None if sensor1_noise is None
               else ReferenceSensor((80, 60), K, noise_sigma_mm=sensor1_noise))
    return Rig(sensor2=calib, axis=TurningAxis(np.zeros(3), np.array([0.0, -1, 0])),
               delta_alpha_deg=0.0, specimen_angle_deg=0.0, T_wcs_to_gt=np.eye(4),
               T_wcs_to_s=np.eye(4), sensor1=sensor1, uncertainty=uncertainty)


def _wall_inputs():
    """A wall Z = 400 mm before sensor1 = sensor2: raster point (rx, ry) at pixel (rx, ry)."""
    rx, ry = (v.ravel() for v in np.meshgrid(np.arange(80), np.arange(60)))
    wall = np.column_stack([(rx - 39.5) * Z / F, (ry - 29.5) * Z / F, np.full(rx.size, Z)])
    images = [(np.zeros((60, 80), np.uint8), np.zeros((60, 80), np.uint8))]
    return SceneInputs("wall", 0.0, [0], images, wall, np.column_stack([rx, ry]))


def _ray_z():
    """The z component of sensor1's unit ray through each pixel of the wall (60, 80)."""
    u, v = np.meshgrid((np.arange(80) - 39.5) / F, (np.arange(60) - 29.5) / F)
    return 1.0 / np.sqrt(u * u + v * v + 1.0)


def _sample(rig, dz=0.0):
    """A candidate true rig: the nominal one with sensor2 moved by `dz` mm along its axis."""
    calib = rig.sensor2
    return RigSample(sensor2_raw=(calib.K1, calib.D1, calib.K2, calib.D2, calib.R, calib.T),
                     axis=rig.axis, delta_alpha_deg=0.0, T_wcs_to_gt=np.eye(4),
                     T_wcs_to_s=make_transform(np.eye(3), [0.0, 0.0, dz]), scale_factor=1.0)


def test_a_plane_at_known_depth_has_the_analytic_sensor1_uncertainty():
    sigma = 0.05
    rig = _wall_rig(RigUncertainty("bootstrap", sigma, 0.0, ()))
    outputs = annotate_scene(_wall_inputs(), rig)
    u = outputs.uncertainty.total()
    valid = np.isfinite(outputs.disparity0)
    assert valid.mean() > 0.9
    # every pixel centre is a raster point: its weight is 1; the plane has no curvature
    expected = SLOPE * sigma * _ray_z()
    np.testing.assert_allclose(u[valid], expected[valid], rtol=1e-6)
    assert outputs.uncertainty.sources == ("sensor1_noise", "sensor1_outliers", "interpolation",
                                           "occlusion_edge")
    assert np.all(np.isinf(u[~valid]))


def test_sensor1_noise_on_a_slanted_plane_seen_from_aside_is_the_fixed_pixel_error():
    """sensor1 150 mm beside sensor2 scans the plane Z = 400 + 0.8 X: moving every point
    1 µm along its ray changes the rasterised disparity at each pixel by Σ cᵢ eᵢ · 1 µm."""
    rig = _wall_rig()
    centre = np.array([-150.0, 0.0, 0.0])  # sensor1 in s_rect; its axes are sensor2's
    u, v = (g.ravel() for g in np.meshgrid(np.linspace(0.1, 0.65, 60), np.linspace(-0.2, 0.2, 40)))
    depth = (400.0 + 0.8 * centre[0]) / (1.0 - 0.8 * u)
    points_gt = depth[:, None] * np.column_stack([u, v, np.ones_like(u)])
    index = np.column_stack([np.tile(np.arange(60), 40), np.repeat(np.arange(40), 60)])
    T = make_transform(np.eye(3), centre)

    def rasterised(points):
        projection = project_to_rectified(points + centre, rig.sensor2)
        positions = np.column_stack([projection.x_left, projection.y])
        return tmrp(positions, projection.disparity, index, (60, 80), "max"), projection

    before, projection = rasterised(points_gt)
    step = 1e-3
    moved = points_gt * (1.0 + step / np.linalg.norm(points_gt, axis=1))[:, None]
    change = (rasterised(moved)[0] - before) / step
    positions = np.column_stack([projection.x_left, projection.y])
    slope = cloud_disparity_slope(projection.disparity, positions, index)
    # d = f B (1 - 0.8 (x - cx) / f) / 400: ∇d = (-0.8 B / 400, 0)
    np.testing.assert_allclose(slope, np.broadcast_to([-0.8 * B / 400.0, 0.0], slope.shape),
                               atol=1e-9)
    deviation = np.sqrt(sensor1_point_variances(points_gt, points_gt + centre, T, rig.sensor2,
                                                1.0, slope))
    predicted = tmrp(positions, deviation, index, (60, 80), "max")
    inner = sc.interior(np.isfinite(before), 2)
    assert inner.sum() > 500 and np.all(change[inner] < 0)  # one sign: no cancellation
    np.testing.assert_allclose(predicted[inner], -change[inner], rtol=2e-3)
    # without the image shift the prediction is wrong by far more
    plain = tmrp(positions, np.sqrt(sensor1_point_variances(
        points_gt, points_gt + centre, T, rig.sensor2, 1.0)), index, (60, 80), "max")
    assert np.median(np.abs(plain[inner] / -change[inner] - 1)) > 0.1


def test_sensor1_sigma_comes_from_the_rig_then_sensor1_then_the_default():
    section = RigUncertainty("bootstrap", 0.03, 0.0, ())
    assert UncertaintyModel.of_rig(_wall_rig(section, 0.07)).sensor1_noise_mm == 0.03
    no_figure = RigUncertainty("bootstrap", None, 0.0, ())
    assert UncertaintyModel.of_rig(_wall_rig(no_figure, 0.07)).sensor1_noise_mm == 0.07
    model = UncertaintyModel.of_rig(_wall_rig())
    assert (model.sensor1_noise_mm, model.sensor1_noise_from) == (DEFAULT_SENSOR1_NOISE_MM,
                                                                   "default")


def test_table_angle_sigma_gives_the_analytic_fixed_pixel_error():
    """The table turns the wall about sensor2's vertical axis: at pixel column x the depth
    changes by Z u per radian (u = (x - cx) / f), the disparity by f B u / Z; the turn is off
    by two stops' errors (the scan at 0, the view at the scene's angle): √2 σ_α."""
    sigma_deg = 0.05
    rig = _wall_rig(RigUncertainty("bootstrap", 0.0, sigma_deg, ()))
    outputs = annotate_scene(_wall_inputs(), rig)
    table = outputs.uncertainty.variances["table_angle"]
    valid = np.isfinite(outputs.disparity0)
    u_columns = (np.arange(80) - 39.5) / F
    expected = 2 * (np.radians(sigma_deg) * F * B * u_columns / Z) ** 2
    inner = sc.interior(valid, 1)
    # u is interpolated linearly between every 8th column: exact but where u = 0 between
    expected = np.broadcast_to(expected, table.shape)
    away = inner & (np.abs(np.arange(80) - 39.5) > 8)
    np.testing.assert_allclose(table[away], expected[away], rtol=1e-6)
    np.testing.assert_allclose(table[inner], expected[inner], atol=0.02 * expected.max())
    assert outputs.uncertainty.sources == ("sensor1_noise", "sensor1_outliers", "interpolation",
                                           "occlusion_edge", "table_angle")


def test_calibration_samples_give_the_variance_of_the_fixed_pixel_error():
    """Two samples move sensor2 by ±δ along its axis: e = f B (1/(Z ± δ) - 1/Z)."""
    delta = 2.0
    rig = _wall_rig()
    samples = (_sample(rig, delta), _sample(rig, -delta))
    rig = dataclasses.replace(rig, uncertainty=RigUncertainty("bootstrap", 0.0, 0.0, samples))
    outputs = annotate_scene(_wall_inputs(), rig)
    calibration = outputs.uncertainty.variances["calibration"]
    valid = np.isfinite(outputs.disparity0)
    expected = (F * B * delta / (Z**2 - delta**2)) ** 2
    np.testing.assert_allclose(calibration[valid], expected, rtol=1e-6)
    assert "calibration" in outputs.uncertainty.sources
    shares = outputs.uncertainty.shares()
    assert shares["calibration"] == pytest.approx(1.0)


def _half_pixel_wall_inputs(materials=None):
    """The wall with raster point (rx, ry) at pixel (rx + 0.5, ry + 0.5): every pixel centre
    is a raster cell's centre, mid-way on both diagonals, which TMRP both uses: weights 1/4
    on the four corners, so Σ wᵢ² = 1/4 but Σ wᵢ = 1."""
    rx, ry = (v.ravel() for v in np.meshgrid(np.arange(80), np.arange(60)))
    wall = np.column_stack([(rx - 39.0) * Z / F, (ry - 29.0) * Z / F, np.full(rx.size, Z)])
    images = [(np.zeros((60, 80), np.uint8), np.zeros((60, 80), np.uint8))]
    return SceneInputs("wall", 0.0, [0], images, wall, np.column_stack([rx, ry]),
                       materials=materials)


TRANSLUCENT = CODE_OF_KIND["translucent"]


def test_a_material_bias_is_carried_by_the_weights_and_its_noise_scaled_by_its_factor():
    """Left half diffuse (the specimens' coating: not stated), right half translucent
    (noise ×2, bias σ 0.03 mm). At a cell's centre the noise of its four points averages
    down by 2; the bias, one offset for all of them, does not."""
    sigma, bias = 0.05, 0.03
    materials = np.zeros((60, 80), np.uint8)
    materials[:, 40:] = TRANSLUCENT
    section = RigUncertainty("bootstrap", sigma, 0.0, (),
                             {"translucent": Sensor1Material(2.0, bias)})
    outputs = annotate_scene(_half_pixel_wall_inputs(materials), _wall_rig(section))
    components = outputs.uncertainty
    assert components.sources == ("sensor1_noise", "sensor1_bias", "sensor1_outliers",
                                  "interpolation", "occlusion_edge")
    inner = sc.interior(np.isfinite(outputs.disparity0), 2)
    factor = np.where(materials == TRANSLUCENT, 2.0, 1.0)
    # f B / Z² times the rays' z, nearly constant over a cell (hence the tolerance)
    expected_noise = (factor * SLOPE * sigma * _ray_z()) ** 2 / 4
    np.testing.assert_allclose(components.variances["sensor1_noise"][inner],
                               expected_noise[inner], rtol=2e-3)
    expected_bias = np.where(materials == TRANSLUCENT, SLOPE * bias * _ray_z(), 0.0) ** 2
    np.testing.assert_allclose(components.variances["sensor1_bias"][inner],
                               expected_bias[inner], rtol=2e-3, atol=1e-12)


def test_without_a_material_mask_a_pixel_gets_the_largest_figures_stated():
    section = RigUncertainty("bootstrap", 0.05, 0.0, (),
                             {"translucent": Sensor1Material(2.0, 0.01),
                              "specular": Sensor1Material(3.0, 0.004)})
    outputs = annotate_scene(_wall_inputs(), _wall_rig(section))
    valid = np.isfinite(outputs.disparity0)
    np.testing.assert_allclose(outputs.uncertainty.variances["sensor1_noise"][valid],
                               ((3.0 * SLOPE * 0.05) * _ray_z()[valid]) ** 2, rtol=1e-6)
    np.testing.assert_allclose(outputs.uncertainty.variances["sensor1_bias"][valid],
                               ((SLOPE * 0.01) * _ray_z()[valid]) ** 2, rtol=1e-6)


def test_a_gross_outlier_point_is_covered_by_its_offset_and_its_neighbours_are_not():
    """One wall point 2 mm deeper along its ray: off its neighbours' midpoints by
    r = f B (1/Z - 1/(Z + 2 r_z)) px, far beyond 6 σ; TMRP gives its own pixel weight 1."""
    inputs = _wall_inputs()
    points = inputs.points_gt.copy()
    index = 30 * 80 + 50  # raster point (50, 30), at pixel (50, 30)
    ray = points[index] / np.linalg.norm(points[index])
    points[index] += 2.0 * ray
    rig = _wall_rig(RigUncertainty("bootstrap", 0.05, 0.0, ()))
    outputs = annotate_scene(dataclasses.replace(inputs, points_gt=points), rig)
    outliers = outputs.uncertainty.variances["sensor1_outliers"]
    depth = points[index, 2]
    expected = F * B * (1.0 / Z - 1.0 / depth)
    assert np.sqrt(outliers[30, 50]) == pytest.approx(expected, rel=1e-6)
    assert abs(outputs.disparity0[30, 50] - F * B / Z) == pytest.approx(expected, rel=1e-4)
    far = np.ones(outliers.shape, bool)
    far[29:32, 49:52] = False
    assert np.all(outliers[far & np.isfinite(outputs.disparity0)] == 0)


def test_the_sensitivity_is_the_disparity_change_per_mm_deeper():
    """Straight ahead, Z = 400: d = f B / Z falls by f B / Z² per mm."""
    point = np.array([[0.0, 0.0, Z]])
    calib = SimpleNamespace(focal=F, baseline=B)
    assert sensor1_point_sensitivity(point, point, np.eye(4), calib)[0] == pytest.approx(
        -SLOPE)


def test_the_material_figures_survive_the_rig_file_and_bad_ones_are_refused(tmp_path):
    materials = {"translucent": Sensor1Material(2.0, 0.03), "specular": Sensor1Material(4.0)}
    rig = _wall_rig(RigUncertainty("bootstrap", 0.03, 0.0, (), materials))
    save_rig(tmp_path / "rig.yaml", rig)
    assert load_rig(tmp_path / "rig.yaml").uncertainty.sensor1_materials == materials
    model = UncertaintyModel.of_rig(rig)
    assert model.materials[TRANSLUCENT] == Sensor1Material(2.0, 0.03)
    with pytest.raises(InputError, match=r"translucent.bias_sigma_mm: must be >= 0"):
        sensor1_materials({"materials": {"translucent": {"bias_sigma_mm": -1}}},
                          "capture.yaml", "sensor1")


def test_the_interpolation_bound_is_an_eighth_of_the_second_difference():
    rx = np.arange(8)
    index = np.column_stack([np.tile(rx, 3), np.repeat([0, 1, 2], 8)])
    curved = 0.5 * index[:, 0] ** 2.0 + 0.25 * index[:, 1] ** 2.0  # Δ² = 1 along x, 0.5 along y
    bounds = interpolation_point_bounds(curved, index, np.zeros(len(index)))
    np.testing.assert_allclose(bounds, (1.0 + 0.5) / 8)
    # a step to another surface beside the point does not count
    stepped = np.where(index[:, 0] >= 4, 100.0, 0.0)
    bounds = interpolation_point_bounds(stepped, index, np.zeros(len(index)))
    np.testing.assert_allclose(bounds, 0.0)
    # noise alone (its second differences' variance 6 σ²) is not curvature
    rng = np.random.default_rng(1)
    noisy = rng.normal(0.0, 0.01, len(index))
    assert np.median(interpolation_point_bounds(noisy, index, np.full(len(index), 1e-4))) < \
        np.median(interpolation_point_bounds(noisy, index, np.zeros(len(index))))


def test_a_crease_between_raster_points_counts_at_the_points_beside_it():
    # d = s |rx - 4.5|: the slope turns from -s to +s between points 4 and 5, so only the
    # triples centred on 4 and 5 see it (Δ² = s), and over two steps those centred on 3..6
    # (s/4, 3s/4, 3s/4, s/4). The largest around points 3..6: s over one step, 3s/4 over
    # two; 0 over one step around the others, which caps them. The smallest of three
    # around each point is 0 everywhere.
    s = 0.1
    rx = np.arange(10)
    index = np.column_stack([np.tile(rx, 3), np.repeat([0, 1, 2], 10)])
    creased = s * np.abs(index[:, 0] - 4.5)
    bounds = interpolation_point_bounds(creased, index, np.zeros(len(index)))
    beside = np.isin(index[:, 0], [3, 4, 5, 6])
    np.testing.assert_allclose(bounds[beside], 0.75 * s / 8)
    np.testing.assert_allclose(bounds[~beside], 0.0, atol=1e-15)


def test_the_material_maps_of_an_empty_box_are_empty():
    # a scene without ground truth has an empty box of valid pixels
    model = UncertaintyModel(0.03, "default", materials={TRANSLUCENT: Sensor1Material(2.0, 0.03)})
    factor, bias = model.material_maps(np.zeros((0, 0), np.uint8), (0, 0))
    assert factor.shape == bias.shape == (0, 0)


def test_curvature_under_sensor1s_noise_is_read_over_two_raster_steps():
    # Δ² = 0.02 px per raster step², below the one-step difference's noise √6 σ = 0.024 px
    # (which left the bound at 0), 4x that over two steps
    rx, ry = (v.ravel() for v in np.meshgrid(np.arange(40), np.arange(40)))
    index = np.column_stack([rx, ry])
    rng = np.random.default_rng(3)
    noise = np.full(len(index), 0.01**2)
    curved = 0.5 * 0.02 * rx**2.0 + rng.normal(0.0, 0.01, len(index))
    ratio = np.median(interpolation_point_bounds(curved, index, noise)) / (0.02 / 8)
    # the largest of three noisy triples reads a curvature at the noise's level high
    assert 0.8 < ratio < 1.6
    # a step beside the point is capped at the one-step triples' noise, not 100 / 4 / 8 px
    stepped = np.where(rx >= 20, 100.0, 0.0) + rng.normal(0.0, 0.01, len(index))
    bounds = interpolation_point_bounds(stepped, index, noise)
    assert bounds[(rx == 19) | (rx == 20)].max() < 2 * 3 * np.sqrt(6) * 0.01 / 8


def test_without_uncertainty_or_full_resolution_nothing_is_computed():
    outputs = annotate_scene(_wall_inputs(), _wall_rig(), AnnotateParams(uncertainty=False))
    assert outputs.uncertainty is None
    # disp0GT_unc.pfm is full resolution's
    outputs = annotate_scene(_wall_inputs(), _wall_rig(), AnnotateParams(resolutions=["half"]))
    assert outputs.uncertainty is None


@pytest.fixture(scope="module")
def older_rig_dataset(tmp_path_factory):
    """The sphere capture annotated with a rig file without an uncertainty section."""
    root = tmp_path_factory.mktemp("uncertainty")
    rig = sc.make_rig()
    rig = dataclasses.replace(rig, sensor1=dataclasses.replace(rig.sensor1, noise_sigma_mm=0.02))
    capture = sc.make_capture(root / "capture", rig, 2, 1)
    rig_path = sc.save_test_rig(root / "rig.yaml", rig)
    assert "uncertainty" not in rig_path.read_text()
    result = annotate_capture(capture, rig_path, root / "dataset", workers=1)
    return root / "dataset", result


def test_the_uncertainty_file_is_inf_exactly_where_the_ground_truth_is_invalid(older_rig_dataset):
    dataset, _ = older_rig_dataset
    for scene_id in ("scene_000", "scene_001"):
        folder = scene_dir(dataset, scene_id)
        disparity = read_pfm(folder / "disp0GT.pfm")
        u = _raw_pfm(folder / UNCERTAINTY_FILE)
        assert u.shape == disparity.shape and u.dtype == np.float32
        np.testing.assert_array_equal(np.isposinf(u), ~np.isfinite(disparity))
        assert not np.isnan(u).any()
        valid = np.isfinite(disparity)
        assert np.all(u[valid] >= 0) and np.all(np.isfinite(u[valid]))
        # noise of 0.02 mm at about 370 mm (f = 200 px, B = 60 mm): of the order of 0.002 px
        assert 5e-4 < np.median(u[valid]) < 0.02


def test_manifest_and_summary_give_u_and_say_an_older_rig_covers_sensor1_noise_only(
        older_rig_dataset):
    dataset, result = older_rig_dataset
    for entry in read_manifest(dataset).scenes:
        assert entry.uncertainty["sources"] == ["sensor1_noise", "sensor1_outliers",
                                                "interpolation", "occlusion_edge"]
        assert 0 < entry.uncertainty["median_px"] <= entry.uncertainty["p95_px"]
        assert UNCERTAINTY_FILE in entry.files
        u = read_pfm(scene_dir(dataset, entry.id) / UNCERTAINTY_FILE)
        assert entry.uncertainty["median_px"] == pytest.approx(np.nanmedian(u), abs=1e-6)
    notes = " ".join(result.notes)
    assert "ground-truth uncertainty u (k = 1)" in notes
    assert "u covers sensor1 noise only" in notes


def test_a_rig_with_uncertainty_lists_its_sources_and_no_such_note(tmp_path):
    rig = sc.make_rig()
    rig = dataclasses.replace(rig, uncertainty=RigUncertainty(
        "bootstrap", 0.02, 0.01, (_sample(rig, 0.5), _sample(rig, -0.5))))
    capture = sc.make_capture(tmp_path / "capture", rig, 1, 1)
    rig_path = sc.save_test_rig(tmp_path / "rig.yaml", rig)
    result = annotate_capture(capture, rig_path, tmp_path / "dataset", workers=1)
    entry = read_manifest(tmp_path / "dataset").scenes[0]
    assert entry.uncertainty["sources"] == ["sensor1_noise", "sensor1_outliers", "interpolation",
                                            "occlusion_edge", "table_angle", "calibration"]
    assert not any("sensor1 noise only" in note or "no calibration error" in note
                   for note in result.notes)


def test_a_rig_section_without_samples_is_said_to_cover_no_calibration_error():
    scene = SimpleNamespace(uncertainty={"median_px": 0.01, "p95_px": 0.02, "sources": [
        "sensor1_noise", "sensor1_outliers", "interpolation", "table_angle"]})
    assert "no calibration error" in uncertainty_notes([scene], rig_has_uncertainty=True)[1]
    empty = SimpleNamespace(uncertainty={"median_px": None, "p95_px": None, "sources": []})
    assert uncertainty_notes([empty], rig_has_uncertainty=False) == []


def test_background_fill_pixels_get_the_fill_uncertainty(tmp_path):
    rig = sc.make_rig()
    capture = sc.make_capture(tmp_path / "capture", rig, 1, 1, with_cloud=True)
    rig_path = sc.save_test_rig(tmp_path / "rig.yaml", rig)
    annotate_capture(capture, rig_path, tmp_path / "dataset", AnnotateParams(background_fill=True),
                     workers=1)
    folder = scene_dir(tmp_path / "dataset", "scene_000")
    filled = read_image(folder / "fill0.png") == 255
    u = read_pfm(folder / UNCERTAINTY_FILE)
    assert filled.sum() > 100
    assert np.all(u[filled] >= FILL_UNCERTAINTY_PX)
    # sensor1's pixels are good to far below the fill's, but beside a nearer surface, where
    # they may show either (occlusion_edge)
    sensor1 = ~filled & np.isfinite(u)
    beside_edge = occlusion_edge_bounds(read_pfm(folder / "disp0GT.pfm"), 3.0) > 0
    assert np.all(u[sensor1 & ~beside_edge] < 0.5)
    assert np.mean(beside_edge[sensor1]) < 0.1


def _raw_pfm(path):
    """A PFM file's pixels as stored (read_pfm turns +inf into NaN), bottom row first undone."""
    data = path.read_bytes()
    header_end = 0
    for _ in range(3):
        header_end = data.index(b"\n", header_end) + 1
    width, height = (int(v) for v in data.split(b"\n")[1].split())
    pixels = np.frombuffer(data[header_end:], dtype="<f4").reshape(height, width)
    return pixels[::-1]


def test_occlusion_edge_bounds_the_far_pixels_beside_a_nearer_surface():
    """A near plateau (d = 30) over a far tilted plane (d = 5 + 0.2 x): the far pixels within
    two steps of the plateau get the jump, those farther and the plateau itself nothing."""
    x = np.arange(20.0)
    disparity = np.tile(5.0 + 0.2 * x, (12, 1))
    disparity[4:8, 8:12] = 30.0
    bound = occlusion_edge_bounds(disparity, 1.8)  # ceil: two steps
    assert np.all(bound[4:8, 8:12] == 0)  # the near surface
    # the far pixel just left of the plateau: 30 - d(7) + the slope's step back (0.2)
    assert bound[5, 7] == pytest.approx(30.0 - disparity[5, 7] - 0.2)
    assert bound[5, 6] > 20 and bound[5, 12] > 20 and bound[2, 9] > 20
    assert bound[5, 5] == 0 and bound[5, 14] == 0 and bound[1, 9] == 0
    assert bound[10, 2] == 0  # a plane on its own is no edge, however tilted


def test_the_stacked_projection_is_opencvs_for_every_distortion_model():
    """Three cameras at once, each with its own K and D (4 ... 14 coefficients)."""
    rng = np.random.default_rng(3)
    points = np.column_stack([rng.uniform(-150, 150, 200), rng.uniform(-100, 100, 200),
                              rng.uniform(400, 900, 200)])
    for count in (4, 5, 8, 12, 14):
        cameras = [(np.array([[900.0 + 40 * c, 0, 640 + c], [0, 905.0 - 30 * c, 480], [0, 0, 1]]),
                    rng.normal(0, 0.03, count)) for c in range(3)]
        expected = [cv2.projectPoints(points, np.zeros(3), np.zeros(3), K, D)[0][:, 0]
                    for K, D in cameras]
        padded = np.array([np.pad(D, (0, 14 - count)) for _, D in cameras])
        got = _distorted_pixels(np.broadcast_to(points, (3, *points.shape)),
                                np.array([K for K, _ in cameras]), padded)
        np.testing.assert_allclose(got, np.array(expected), rtol=0, atol=1e-9)


def _distorted_rig(samples=()):
    K1 = np.array([[1000.0, 0, 330], [0, 1002.0, 238], [0, 0, 1]])
    K2 = np.array([[990.0, 0, 318], [0, 991.0, 244], [0, 0, 1]])
    D1, D2 = np.array([-0.06, 0.09, 4e-4, -3e-4, 0.0]), np.array([-0.05, 0.07, -2e-4, 1e-4, 0.01])
    R = rotation_about_axis([0.1, 1.0, 0.05], np.radians(1.5))
    calib = rectify_calibration(K1, D1, K2, D2, R, [-80.0, 0.5, 1.0], (640, 480))
    T_wcs_to_s = make_transform(rotation_about_axis([1.0, 0, 0], 0.3), [5.0, -20.0, 600.0])
    return Rig(sensor2=calib, axis=TurningAxis(np.array([0.0, 0.0, 10.0]),
                                               np.array([0.0, -1.0, 0.02])),
               delta_alpha_deg=0.0, specimen_angle_deg=0.0,
               T_wcs_to_gt=make_transform(rotation_about_axis([0, 1.0, 0], 0.4), [50.0, 0, 550]),
               T_wcs_to_s=T_wcs_to_s,
               uncertainty=RigUncertainty("bootstrap", 0.0, 0.0, tuple(samples)))


def _perturbed_samples(rig, count, rng):
    """Candidate rigs: every parameter of the chain and of the raw cameras moved a little."""
    calib, samples = rig.sensor2, []
    for _ in range(count):
        raw = tuple(np.asarray(value, float) + rng.normal(0, 1e-3, np.shape(value))
                    * np.abs(value).max()
                    for value in (calib.K1, calib.D1, calib.K2, calib.D2, calib.R, calib.T))
        axis = TurningAxis(rig.axis.point + rng.normal(0, 0.2, 3),
                           rig.axis.direction + rng.normal(0, 1e-3, 3))
        moved = make_transform(rotation_about_axis(rng.normal(0, 1, 3), 1e-4),
                               rng.normal(0, 0.05, 3))
        samples.append(RigSample(sensor2_raw=raw, axis=axis, delta_alpha_deg=0.0,
                                 T_wcs_to_gt=moved @ rig.T_wcs_to_gt,
                                 T_wcs_to_s=moved @ rig.T_wcs_to_s, scale_factor=1.0))
    return samples


def test_the_samples_projected_at_once_give_the_variance_of_a_loop_over_them():
    """The calibration term's stacked chains against each sample's own chain, projected
    with cv2.projectPoints and rectified sample by sample (the plain way)."""
    rng = np.random.default_rng(5)
    rig = _distorted_rig()
    samples = _perturbed_samples(rig, 6, rng)
    angle, calib = 37.0, rig.sensor2
    points_gt = apply_transform(rig.at_table_angle(angle).T_s_to_gt, np.column_stack(
        [rng.uniform(-60, 60, 50), rng.uniform(-40, 40, 50), rng.uniform(550, 650, 50)]))
    slope = rng.normal(0, 0.05, (2, 50))
    got = _calibration_variance(points_gt, slope, calib,
                                _calibration_chains(rig, rig.at_table_angle(angle), samples))

    def seen(raw, T_gt_to_s):
        K1, D1, K2, D2, R, T = raw
        points_s = apply_transform(T_gt_to_s, points_gt)
        left = cv2.projectPoints(points_s, np.zeros(3), np.zeros(3), K1, D1)[0]
        right = cv2.projectPoints(points_s @ R.T + T, np.zeros(3), np.zeros(3), K2, D2)[0]
        left, right = (cv2.undistortPointsIter(pixels, K, D, R_rect, P, criteria)[:, 0]
                       for pixels, K, D, R_rect, P in ((left, calib.K1, calib.D1, calib.R1,
                                                        calib.P1),
                                                       (right, calib.K2, calib.D2, calib.R2,
                                                        calib.P2)))
        return left[:, 0], left[:, 1], left[:, 0] - right[:, 0]

    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
    x0, y0, d0 = seen((calib.K1, calib.D1, calib.K2, calib.D2, calib.R, calib.T),
                      rig.at_table_angle(angle).T_gt_to_s)
    errors = []
    for sample in samples:
        x, y, d = seen(sample.sensor2_raw, sample.T_gt_to_s(angle))
        errors.append((d - d0) - slope[0] * (x - x0) - slope[1] * (y - y0))
    expected = np.var(errors, axis=0)
    assert expected.min() > 1e-6  # the samples do move the points
    np.testing.assert_allclose(got, expected, rtol=1e-9)


def test_the_sampled_fields_are_bilinear_between_the_valid_nodes():
    """A linear field is exact wherever a pixel's four nodes (every 8th pixel) are valid,
    and at the pixels without a valid node around them, which are evaluated themselves."""
    valid = np.zeros((48, 64), bool)
    valid[5:41, 3:51] = True
    valid[44, 60] = True  # alone: no valid node around it

    def linear(rows, columns):
        return np.stack([2.0 + 0.5 * rows - 0.25 * columns, 1.0 + 0.1 * columns])

    box = _valid_box(valid)
    fields = _sampled_fields(valid, box, linear, 8)
    rows, columns = np.mgrid[box]
    expected = np.where(valid[box], linear(rows, columns), 0.0)
    node_rows, node_columns = np.arange(0, 48, 8), np.arange(0, 64, 8)
    inside = ((rows >= 8) & (rows <= node_rows[-1]) & (columns >= 8)
              & (columns <= node_columns[-1]) & valid[box])
    # cells whose four corners are valid: node rows 8 ... 40, node columns 8 ... 48
    inside &= (rows <= 40) & (columns <= 48)
    np.testing.assert_allclose(fields[:, inside], expected[:, inside], rtol=1e-12)
    lonely = (rows == 44) & (columns == 60)
    np.testing.assert_allclose(fields[:, lonely], expected[:, lonely], rtol=1e-12)
    assert np.all(fields[:, ~valid[box]] == 0.0)
