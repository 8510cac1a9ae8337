"""Sensor2's raw NIR stereo images (and camera3's mono image) by ray tracing the scene.

One ray per raw pixel centre leaves each camera through its lens model (the K, D of the
true rig, undistorted once per camera with OpenCV and cached); the numba tracer of
:mod:`._render_kernel` follows it through refraction, Fresnel reflection, mirrors and metal
to textured diffuse surfaces and shades every lighting of the scene from the same paths.
Where a camera's ray meets the lab-fixed background first, its surface and textured albedo
are traced once per background and camera (every scene of a capture has the same) and only
shaded per scene.
Before the sensor, the lens darkens the image toward its corners (vignetting, a radial
polynomial) and blurs it (a Gaussian), and each camera has its own gain (:class:`LensEffects`,
from ``sensor2.blur_sigma_px``, ``vignetting`` and ``gain``, docs/design.md §5). The sensor
then turns radiance into 8-bit grey values: a fixed exposure, shot noise (Poisson, as
Gaussian with variance proportional to the signal), read noise, and rounding with
saturation at 255 — highlights clip as they do on a real camera.

Radiance units: a white Lambertian surface facing the emitter at the table centre's
distance receives irradiance 1; :data:`EXPOSURE_DN` grey values per unit radiance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from transpec3d.sim._render_kernel import (BACKGROUND_TRACED, background_surfaces,
                                           expose_pixels, render_radiance)
from transpec3d.sim.camera_scale import scaled_camera
from transpec3d.sim.lighting import emitter_positions  # noqa: F401  (API of the renderer)
from transpec3d.sim.trace import (NEAR_MARGIN, PackedScene, background_key, background_only,
                                  camera_rays, object_spheres, pixel_directions, remember)

EXPOSURE_DN = 255.0
AMBIENT_IRRADIANCE = 0.25
FULL_WELL_ELECTRONS = 10000.0
READ_NOISE_DN = 1.0
_DIRECTION_CACHE: dict[tuple, np.ndarray] = {}
_DIRECTION_CACHE_SIZE = 4
#: :func:`._render_kernel.background_surfaces` per background and camera: sensor2's two
#: cameras and camera3 (41 bytes a pixel).
_SURFACE_CACHE: dict[bytes, tuple[np.ndarray, ...]] = {}
_SURFACE_CACHE_SIZE = 3
_VIGNETTING_CACHE: dict[tuple, np.ndarray] = {}


@dataclass(frozen=True)
class LensEffects:
    """What sensor2's lenses and cameras do to the radiance before exposure.

    Attributes
    ----------
    blur_sigma_px : float
        Standard deviation of the Gaussian lens blur at the rig's raw size (px).
    vignetting : tuple of float
        ``(k1, k2)`` of the relative illumination ``1 + k1 r² + k2 r⁴``, r the distance from
        the principal point over the half diagonal of the image.
    gains : tuple of float
        Gain of the left and the right camera.

    Examples
    --------
    >>> LensEffects().vignetting_factor(np.eye(3), (3, 1)).tolist()
    [[1.0, 1.0, 1.0]]
    """

    blur_sigma_px: float = 0.0
    vignetting: tuple[float, float] = (0.0, 0.0)
    gains: tuple[float, float] = (1.0, 1.0)

    @classmethod
    def from_config(cls, config: dict, rig_truth) -> LensEffects:
        """The effects of a simulator configuration, the blur scaled to the rig's size."""
        s2 = config["sensor2"]
        scale = rig_truth.sensor2.raw_size[0] / s2["raw_size"][0]
        return cls(blur_sigma_px=float(s2["blur_sigma_px"]) * scale,
                   vignetting=tuple(s2["vignetting"]), gains=tuple(s2["gain"]))

    def vignetting_factor(self, K, size) -> np.ndarray:
        """Relative illumination (H, W) of a camera with matrix `K` and `size` (W, H);
        read-only, kept for the cameras last asked for (every scene's are the same)."""
        width, height = (int(v) for v in size)
        key = (np.asarray(K, dtype=float).tobytes(), width, height, self.vignetting)
        factor = _VIGNETTING_CACHE.get(key)
        if factor is None:
            x = np.arange(width) - float(K[0, 2])
            y = np.arange(height)[:, None] - float(K[1, 2])
            r2 = (x ** 2 + y ** 2) / (0.25 * (width ** 2 + height ** 2))
            k1, k2 = self.vignetting
            factor = np.clip(1.0 + k1 * r2 + k2 * r2 ** 2, 0.0, None)
            factor.setflags(write=False)
            remember(_VIGNETTING_CACHE, key, factor, _SURFACE_CACHE_SIZE)
        return factor

    def apply(self, radiance: np.ndarray, K, size, camera: int,
              size_scale: float = 1.0) -> np.ndarray:
        """Radiance images (L, H, W) of camera `camera` (0 left, 1 right) through the lens."""
        out = radiance * (self.gains[camera] * self.vignetting_factor(K, size))
        sigma = self.blur_sigma_px * size_scale
        if sigma > 0:
            from scipy.ndimage import gaussian_filter  # lazily: a costly import for one use

            out = gaussian_filter(out, sigma=(0.0, sigma, sigma), mode="nearest")
        return out.astype(np.float32)


def render_stereo_raw(packed: PackedScene, rig_truth, emitter_positions_wcs, *,
                      rng: np.random.Generator, size_scale: float = 1.0,
                      lens: LensEffects = LensEffects(),
                      noise_sigma: float = READ_NOISE_DN,
                      full_well_electrons: float = FULL_WELL_ELECTRONS,
                      ambient: float = AMBIENT_IRRADIANCE) -> list[tuple[np.ndarray, np.ndarray]]:
    """Raw, lens-distorted 8-bit images of sensor2, one stereo pair per lighting.

    Parameters
    ----------
    packed : PackedScene
        The scene at sensor2's table angle (wcs).
    rig_truth : transpec3d.rig.model.Rig
        The true rig (sensor2 calibration and ``T_wcs_to_s``).
    emitter_positions_wcs : ndarray (L, 3)
        Emitter position of each lighting (mm, wcs), see :func:`emitter_positions`.
    rng : numpy.random.Generator
        Source of the sensor noise.
    size_scale : float
        Render at this fraction of the rig's raw size (intrinsics scaled to match).
    lens : LensEffects
        Blur, vignetting and gains (none by default).
    noise_sigma : float
        Read noise (grey values, standard deviation).
    full_well_electrons : float
        Electrons at grey value 255; sets the shot noise.
    ambient : float
        Ambient irradiance on diffuse surfaces (relative to the emitters' 1).

    Returns
    -------
    list of (left, right)
        uint8 (H, W) images per lighting; geometry is traced once per camera and shaded
        for all lightings.
    """
    calib = rig_truth.sensor2
    T_s_to_wcs, T_right_to_wcs = sensor2_camera_poses(rig_truth)
    emitters = np.ascontiguousarray(np.asarray(emitter_positions_wcs, dtype=float).reshape(-1, 3))
    power = emitter_powers(emitters, rig_truth)
    views = []
    for camera, (K, D, T_cam_to_wcs) in enumerate(((calib.K1, calib.D1, T_s_to_wcs),
                                                   (calib.K2, calib.D2, T_right_to_wcs))):
        K_scaled, size = scaled_camera(K, calib.raw_size, size_scale)
        radiance = lens.apply(render_radiance_images(packed, K_scaled, D, size, T_cam_to_wcs,
                                                     emitters, power, ambient),
                              K_scaled, size, camera, size_scale)
        views.append([expose(image, rng, read_noise_dn=noise_sigma,
                             full_well_electrons=full_well_electrons) for image in radiance])
    return list(zip(views[0], views[1]))


def render_camera3(packed: PackedScene, rig_truth, rng: np.random.Generator) -> np.ndarray:
    """Camera3's raw mono image (uint8 (H, W)), lit by one emitter beside the camera.

    The emitter stands a quarter of the scene distance above camera3 (its -y), as a lamp
    mounted on the camera would.
    """
    camera = rig_truth.camera3
    T_cam3_to_wcs = rig_truth.T_s_to_wcs @ camera.T_cam3_to_s
    scene_distance = np.linalg.norm(rig_truth.axis.point - T_cam3_to_wcs[:3, 3])
    lamp_cam3 = np.array([0.0, -0.25 * scene_distance, 0.0])
    emitters = (T_cam3_to_wcs[:3, :3] @ lamp_cam3 + T_cam3_to_wcs[:3, 3]).reshape(1, 3)
    radiance = render_radiance_images(packed, camera.K, camera.D, camera.size, T_cam3_to_wcs,
                                      emitters, emitter_powers(emitters, rig_truth),
                                      AMBIENT_IRRADIANCE)
    return expose(radiance[0], rng)


def sensor2_camera_poses(rig_truth) -> tuple[np.ndarray, np.ndarray]:
    """Poses ``T_s_to_wcs`` and ``T_right_to_wcs`` (4, 4) of sensor2's raw cameras."""
    return rig_truth.T_s_to_wcs, rig_truth.T_s_to_wcs @ rig_truth.sensor2.T_right_to_s


def render_radiance_images(packed: PackedScene, K, D, size, T_cam_to_wcs, emitters, power,
                           ambient: float) -> np.ndarray:
    """Radiance (L, H, W) float32 of one raw camera for L emitters (see the module notes)."""
    width, height = (int(v) for v in size)
    camera = _RawCamera(K, D, (width, height), T_cam_to_wcs)
    spheres = object_spheres(packed)
    if spheres is None:  # an unbounded object may be anywhere: every path is traced
        spheres = np.empty((0, 4))
        surfaces = _read_only(np.full(width * height, BACKGROUND_TRACED, dtype=np.int8),
                              np.empty(0), np.empty((0, 3)), np.empty(0))
    else:
        surfaces = _background_surfaces(packed, camera)
    out = np.zeros((emitters.shape[0], width * height), dtype=np.float32)
    render_radiance(camera.origin, camera.rotation, camera.directions, camera.pixel_angle,
                    emitters, np.asarray(power, dtype=float), float(ambient), packed.kind,
                    packed.to_local, packed.params, packed.material, packed.to_object,
                    packed.material_code, packed.refractive_index, packed.albedo,
                    packed.texture_seed, packed.texture_scale_mm, packed.roughness,
                    packed.absorption_per_mm, spheres, NEAR_MARGIN, *surfaces, out)
    return out.reshape(-1, height, width)


@dataclass(frozen=True, eq=False)
class _RawCamera:
    """A raw camera's parameters as the kernels take them."""

    K: np.ndarray
    D: np.ndarray | None
    size: tuple[int, int]
    T_cam_to_wcs: np.ndarray

    @property
    def directions(self) -> np.ndarray:
        return raw_camera_directions(self.K, self.D, self.size)

    @property
    def origin(self) -> np.ndarray:
        return np.ascontiguousarray(self.T_cam_to_wcs[:3, 3])

    @property
    def rotation(self) -> np.ndarray:
        return np.ascontiguousarray(self.T_cam_to_wcs[:3, :3])

    @property
    def pixel_angle(self) -> float:
        return 1.0 / float(np.asarray(self.K)[0, 0])


def _background_surfaces(packed: PackedScene, camera: _RawCamera) -> tuple[np.ndarray, ...]:
    """:func:`._render_kernel.background_surfaces` of the camera in the scene's background
    (state, distance, normal, reflectance), traced once per background and camera."""
    background = background_only(packed)
    D = np.zeros(5) if camera.D is None else camera.D
    key = background_key(background, camera.K, D, camera.size, camera.T_cam_to_wcs)
    surfaces = _SURFACE_CACHE.get(key)
    if surfaces is None:
        n = camera.directions.shape[0]
        surfaces = (np.empty(n, dtype=np.int8), np.empty(n), np.empty((n, 3)), np.empty(n))
        background_surfaces(camera.origin, camera.rotation, camera.directions,
                            camera.pixel_angle, background.kind, background.to_local,
                            background.params, background.material, background.to_object,
                            background.material_code, background.albedo,
                            background.texture_seed, background.texture_scale_mm, *surfaces)
        surfaces = remember(_SURFACE_CACHE, key, _read_only(*surfaces), _SURFACE_CACHE_SIZE)
    return surfaces


def _read_only(*arrays: np.ndarray) -> tuple[np.ndarray, ...]:
    """The arrays, made read-only (one type for the kernel, whichever way they were made)."""
    for array in arrays:
        array.setflags(write=False)
    return arrays


def emitter_powers(emitters: np.ndarray, rig_truth) -> np.ndarray:
    """Emitter powers (L,) that give irradiance 1 at the table centre (the axis point)."""
    return np.sum((emitters - rig_truth.axis.point) ** 2, axis=1)


def expose(radiance: np.ndarray, rng: np.random.Generator, *,
           read_noise_dn: float = READ_NOISE_DN,
           full_well_electrons: float = FULL_WELL_ELECTRONS) -> np.ndarray:
    """Turn radiance (H, W) into a noisy 8-bit image.

    Grey value ``EXPOSURE_DN · radiance`` plus Gaussian noise of variance
    ``signal · 255 / full_well + read_noise²`` (shot and read noise, in grey values),
    rounded and clipped to [0, 255].
    """
    radiance = np.ascontiguousarray(radiance)
    draws = rng.standard_normal(radiance.shape)
    grey = np.empty(radiance.shape, dtype=np.uint8)
    expose_pixels(radiance.reshape(-1), draws.reshape(-1), EXPOSURE_DN,
                  255.0 / full_well_electrons, float(read_noise_dn) ** 2, grey.reshape(-1))
    return grey


def raw_camera_directions(K, D, size, step: int = 1) -> np.ndarray:
    """Unit ray directions of a raw camera's pixel centres in the camera frame.

    Parameters
    ----------
    K : ndarray (3, 3)
    D : array-like or None
        Distortion coefficients (OpenCV order); None for none.
    size : (W, H)
        Image size (px).
    step : int
        Every `step`-th pixel of every `step`-th row, from (0, 0).

    Returns
    -------
    ndarray (⌈H/step⌉ · ⌈W/step⌉, 3)
        Directions row by row, undistorted through (K, D) once and cached per
        (K, D, size, step); each pixel's direction is the same whatever `step`.

    Examples
    --------
    >>> raw_camera_directions(np.eye(3), None, (4, 2), step=2).round(3).tolist()
    [[0.0, 0.0, 1.0], [0.894, 0.0, 0.447]]
    """
    K = np.ascontiguousarray(K, dtype=float)
    D = np.zeros(5) if D is None else np.ascontiguousarray(D, dtype=float).ravel()
    width, height = (int(v) for v in size)
    key = (K.tobytes(), D.tobytes(), (width, height), int(step))
    directions = _DIRECTION_CACHE.get(key)
    if directions is None:
        every_pixel = _DIRECTION_CACHE.get((*key[:3], 1))
        if step == 1:
            _, directions = camera_rays(K, D, size, np.eye(4))
        elif every_pixel is not None:
            directions = every_pixel.reshape(height, width, 3)[::step, ::step].reshape(-1, 3)
        else:  # undistort only the pixels asked for: the cost is per pixel
            xs, ys = np.meshgrid(np.arange(0, width, step, dtype=float),
                                 np.arange(0, height, step, dtype=float))
            directions = pixel_directions(K, D, np.column_stack([xs.ravel(), ys.ravel()]))
        directions = np.ascontiguousarray(directions)
        directions.setflags(write=False)
        remember(_DIRECTION_CACHE, key, directions, _DIRECTION_CACHE_SIZE)
    return directions
