"""Write one scene's ground truth and images into its data-set folder (docs/design.md §6.2).

Files (names relative to ``scenes/<id>/``)::

    im0_<kk>.png im1_<kk>.png   rectified left/right image, lighting kk (camera images are
                                uncompressed PNG: write_image(compress=False))
    undistorted/im0_<kk>.png ...    with --images undistorted: lens distortion removed only
    raw/im0_<kk>.png ...        with --images raw: as read from the capture (8-bit grey)
    calib_opencv.yml            with either: sensor2's K1 D1 K2 D2 R T and R1 R2 P1 P2 Q
                                (OpenCV FileStorage; cv2.stereoRectify reproduces them)
    disp0GT.pfm disp1GT.pfm     left/right ground-truth disparity, float32, +inf invalid
    disp0GT.png                 16-bit grey + alpha, grey = round(64 d), alpha 65535 valid
                                (read it with cv2.IMREAD_UNCHANGED: Pillow and imageio
                                return 8-bit RGBA)
    disp0GT_kitti.png           KITTI style: 16-bit grey, round(256 d), 0 invalid
    mask0.png                   8-bit, 255 where disp0GT is valid
    calib.txt                   Middlebury calibration (cam0, cam1, doffs, baseline, ...)
    fill0.png                   background fill only: 255 where disp0GT comes from the fill
    withheld0.png               occluder mask only: 255 where ground truth was left out
                                because a surface sensor1 cannot measure may hide the point
    lrcheck0.png                255 where disp0GT and disp1GT disagree by > 0.5 px outside
                                occlusions (the left-right self-check)
    materials0.png              with a class-mask source: material code per left pixel
    depth_cam3GT.pfm im_cam3.png    mono variant: camera3 depth (mm) and undistorted image
    disp0GT_unc.pfm             standard uncertainty (k = 1, px) of disp0GT, float32, +inf
                                exactly where disp0GT is invalid (full resolution only;
                                :mod:`transpec3d.annotate.uncertainty`)
    cloud_gt.ply cloud_s_rect.ply   with --clouds: sensor1's object points in both frames
    half/ quarter/              with --resolutions: the files from im0_<kk>.png to
                                materials0.png above at ½ and ¼ resolution, same names; with
                                --resolutions half,quarter only, the scene folder itself
                                holds none of them

(:mod:`transpec3d.annotate.resolutions`, :mod:`transpec3d.annotate.clouds`)
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np

from transpec3d.annotate.clouds import write_scene_clouds
from transpec3d.annotate.scene import SceneOutputs
from transpec3d.dataset.layout import (
    DISPARITY_PNG_SCALE,
    MASK_VALID,
    OPENCV_CALIBRATION,
    UNCERTAINTY_FILE,
    image_name,
    resolution_folder,
    scene_file_names,
    sha256_file,
)
from transpec3d.io.image import is_grey8_png, write_image
from transpec3d.io.pfm import write_pfm
from transpec3d.io.png16 import write_kitti_png, write_png16
from transpec3d.stereo.middlebury import write_calib_txt
from transpec3d.stereo.opencv_storage import write_stereo_storage


def write_scene_outputs(outputs: SceneOutputs, folder: str | os.PathLike) -> dict[str, str]:
    """Write every file of a scene into `folder` (created if missing).

    Parameters
    ----------
    outputs : SceneOutputs
        From :func:`transpec3d.annotate.scene.annotate_scene`.
    folder : path
        Destination folder; the batch writes into a temporary folder and renames it.

    Returns
    -------
    dict
        File name -> SHA-256 hex digest, sorted by name (the manifest's ``files``).
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    _write_pairs(folder, outputs.lightings, outputs.undistorted, "undistorted")
    _write_pairs(folder, outputs.lightings, outputs.raw, "raw", outputs.raw_files)
    if outputs.stereo is not None:
        write_stereo_storage(folder / OPENCV_CALIBRATION, outputs.stereo)
    if outputs.depth_cam3 is not None:
        write_pfm(folder / "depth_cam3GT.pfm", outputs.depth_cam3)
        write_image(folder / "im_cam3.png", outputs.image_cam3, compress=False)
    if outputs.clouds is not None:
        write_scene_clouds(outputs.clouds, folder)
    if outputs.uncertainty is not None:
        write_pfm(folder / UNCERTAINTY_FILE, outputs.uncertainty.total())
    for resolution in outputs.resolutions:
        view = outputs if resolution == "full" else outputs.reduced[resolution]
        (folder / resolution_folder(resolution)).mkdir(exist_ok=True)
        _write_resolution(view, folder / resolution_folder(resolution), outputs.lightings)
    return hash_scene_files(folder)


def _write_pairs(folder: Path, lightings, pairs, kind: str, sources=()) -> None:
    """The left/right images of every lighting of one kind (none when `pairs` is empty),
    uncompressed (camera images: ``write_image(compress=False)``).

    An image whose source file (`sources`, per lighting a left and right path) is an 8-bit
    grey PNG is that file's copy: the same pixels, without encoding them again."""
    if not pairs:
        return
    (folder / image_name(0, 0, kind)).parent.mkdir(exist_ok=True)
    sources = list(sources) or [(None, None)] * len(pairs)
    for lighting, pair, files in zip(lightings, pairs, sources, strict=True):
        for view, (image, source) in enumerate(zip(pair, files)):
            if source is not None and is_grey8_png(source):
                shutil.copyfile(source, folder / image_name(view, lighting, kind))
            else:
                write_image(folder / image_name(view, lighting, kind), image, compress=False)


def _write_resolution(outputs, folder: Path, lightings) -> None:
    """The rectified images, ground truth, masks and ``calib.txt`` of one resolution:
    `outputs` is the SceneOutputs (full) or a ResolutionOutputs."""
    _write_pairs(folder, lightings, outputs.rectified, "rectified")
    write_pfm(folder / "disp0GT.pfm", outputs.disparity0)
    write_png16(folder / "disp0GT.png", outputs.disparity0, DISPARITY_PNG_SCALE)
    write_kitti_png(folder / "disp0GT_kitti.png", outputs.disparity0)
    write_pfm(folder / "disp1GT.pfm", outputs.disparity1)
    write_image(folder / "mask0.png", _mask(np.isfinite(outputs.disparity0)))
    write_calib_txt(folder / "calib.txt", outputs.calib)
    if outputs.fill0 is not None:
        write_image(folder / "fill0.png", _mask(outputs.fill0))
    if outputs.withheld0 is not None:
        write_image(folder / "withheld0.png", _mask(outputs.withheld0))
    write_image(folder / "lrcheck0.png", _mask(outputs.lrcheck0))
    if outputs.materials0 is not None:
        write_image(folder / "materials0.png", outputs.materials0)


def hash_scene_files(folder: str | os.PathLike) -> dict[str, str]:
    """SHA-256 of every file of a scene folder, image folders included (not hidden ones),
    sorted by name (:func:`~transpec3d.dataset.layout.scene_file_names`)."""
    folder = Path(folder)
    return {name: sha256_file(folder / name) for name in scene_file_names(folder)}


def _mask(flags: np.ndarray) -> np.ndarray:
    return np.multiply(flags, MASK_VALID, dtype=np.uint8)
