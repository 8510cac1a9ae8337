"""``transpec3d annotate``: a capture and a rig file in, a stereo data set with ground truth out."""

from __future__ import annotations

import dataclasses

import click

from transpec3d.cli._options import DomainChoice, build, naming_options, out_option, \
    placement_lines, scheduler_option, tmrp_options
from transpec3d.cli._output import emit, summary_options, warn
from transpec3d.cli._progress import progress_reporter


@click.command("annotate")
@click.argument("capture", type=click.Path(file_okay=False))
@click.option("--rig", "rig_path", required=True, type=click.Path(dir_okay=False),
              help="Rig file from `transpec3d calibrate`.")
@out_option(required=True, type=click.Path(file_okay=False), help="Data-set folder.")
@click.option("--workers", type=int, help="Worker processes [number of cores].")
@scheduler_option
@tmrp_options(default_filter="max")
@click.option("--discontinuity", type=click.Choice(["auto", "off"]),
              help="auto (the default without a value jump limit): drop the triangles of "
                   "sensor1's raster whose corners are not neighbours on one surface, decided "
                   "in 3D from the cloud; off: keep every triangle (the reference behaviour) "
                   "or those --max-value-jump / --relative-value-jump keep.")
@click.option("--background", type=DomainChoice("transpec3d.capture.background",
                                                "BACKGROUND_WORDS"),
              help="Override capture.yaml's background removal.")
@click.option("--fill/--no-fill", "background_fill", default=False, show_default=True,
              help="Fill pixels without ground truth from sensor2_cloud.ply (marked in fill0.png).")
@click.option("--mono/--no-mono", default=True, show_default=True,
              help="camera3's depth ground truth (when the capture has camera3 data).")
@click.option("--mask-occluders", "mask_unmeasured_occluders",
              type=DomainChoice("transpec3d.annotate.params", "OCCLUDER_MASK_MODES"),
              default="auto", show_default=True,
              is_flag=False, flag_value="on",
              help="Leave out points that a surface sensor1 cannot measure (metal, thin film) "
                   "may hide from a camera (the pixels they leave are marked in withheld0.png "
                   "and never filled); auto: in the scenes whose scene.yaml lists such a "
                   "material or does not say what its objects are made of.")
@click.option("--keep-occluded", is_flag=True, hidden=True,
              help="The former spelling of --mask-occluders off.")
@click.option("--class-masks", type=click.Path(file_okay=False),
              help="Folder with <scene id>/materials.png, copied to materials0.png.")
@click.option("--images", default="rectified", show_default=True,
              help="sensor2 images written per lighting, comma-separated: rectified (im0_<kk>."
                   "png), undistorted (undistorted/), raw (raw/); with either of the last two "
                   "the OpenCV calibration calib_opencv.yml.")
@click.option("--resolutions", default="full", show_default=True,
              help="Resolutions of the ground truth and rectified images, comma-separated: "
                   "full (the scene folder), half (half/), quarter (quarter/); each rasterised "
                   "by TMRP at its own size, with its own calib.txt (Middlebury's F, H, Q).")
@click.option("--clouds", is_flag=True,
              help="Also write sensor1's object points in the gt frame and in sensor2's "
                   "rectified frame: cloud_gt.ply, cloud_s_rect.ply.")
@summary_options
def annotate_command(capture, rig_path, out, workers, scheduler, raster_filter, max_value_jump,
                     relative_value_jump, discontinuity, background, background_fill, mono,
                     mask_unmeasured_occluders, keep_occluded, class_masks, images, resolutions,
                     clouds, json_mode, quiet):
    """Annotate every scene of CAPTURE into the data set OUT (resumable).

    \b
    Example: transpec3d annotate capture --rig capture/rig.yaml -o dataset --workers 2
    """
    if scheduler in (None, "local") and workers != 1:
        from transpec3d.pipeline._pool import start_default_pool

        start_default_pool("transpec3d.pipeline.annotate")  # it imports while this process does
    from transpec3d.annotate.params import AnnotateParams
    from transpec3d.pipeline.annotate import annotate_capture

    if keep_occluded:
        if mask_unmeasured_occluders == "on":
            raise click.UsageError("--keep-occluded contradicts --mask-occluders on")
        mask_unmeasured_occluders = "off"
    if discontinuity is None:  # a fixed limit asked for replaces the automatic rule
        limited = max_value_jump is not None or relative_value_jump is not None
        discontinuity = "off" if limited else "auto"
    params = build(AnnotateParams, raster_filter=raster_filter, discontinuity=discontinuity,
                   max_value_jump=max_value_jump,
                   relative_value_jump=relative_value_jump, background_fill=background_fill,
                   mono=mono, mask_unmeasured_occluders=mask_unmeasured_occluders,
                   images=tuple(kind.strip() for kind in images.split(",")),
                   resolutions=tuple(name.strip() for name in resolutions.split(",")),
                   clouds=clouds)
    # workers is checked first thing, before anything is read or written
    with naming_options(), progress_reporter(enabled=not quiet) as progress:
        result = annotate_capture(capture, rig_path, out, params, workers=workers,
                                  scheduler=scheduler, progress=progress, class_masks=class_masks,
                                  background=background)
    seconds = result.seconds
    lines = [f"annotated {len(result.annotated)} scene(s), kept {len(result.skipped)} "
             f"finished one(s), in {seconds['wall']:.1f} s -> {result.dataset}",
             *placement_lines(result.placement), *_coverage_lines(result), *result.notes,
             _lr_check_line(result.lr_check_total)]
    stages = [f"{name} {value:.1f}" for name, value in seconds.items() if name != "wall"]
    if stages:
        lines.append("CPU seconds per stage: " + ", ".join(stages))
    summary = {"dataset": result.dataset, "annotated": len(result.annotated),
               "kept": len(result.skipped), "annotated_scenes": result.annotated,
               "kept_scenes": result.skipped, "seconds": seconds,
               "placement": dataclasses.asdict(result.placement),
               "object_coverage": [dataclasses.asdict(c) for c in result.coverage],
               "object_coverage_total": dataclasses.asdict(result.coverage_total),
               "warnings": result.warnings, "notes": result.notes,
               "lr_check": [dataclasses.asdict(c) for c in result.lr_check],
               "lr_check_total": dataclasses.asdict(result.lr_check_total)}
    warn(result.warnings)
    emit(summary, lines, json_mode=json_mode, quiet=quiet)


def _coverage_lines(result) -> list[str]:
    """Per scene and in total: the share of object pixels with ground truth and the share
    the occluder mask withheld (see ``ObjectCoverage``)."""
    width = max(len(c.scene) for c in [*result.coverage, result.coverage_total])
    lines = ["object pixels (covered by sensor1's points) with ground truth / withheld as "
             "possibly hidden (withheld0.png):"]
    for c in [*result.coverage, result.coverage_total]:
        lines.append(f"  {c.scene:<{width}}  {_percent(c.ground_truth_share)} / "
                     f"{_percent(c.withheld_share)} of {c.object_pixels} px")
    return lines


def _lr_check_line(total) -> str:
    """The left-right self-check over all scenes (see ``LRCheck``)."""
    share = "–" if total.share != total.share else f"{100 * total.share:.4f}"
    return (f"left-right self-check: {total.disagreeing_pixels} of {total.valid_pixels} valid "
            f"px ({share} %) disagree by more than 0.5 px outside occlusions (lrcheck0.png)")


def _percent(share: float) -> str:
    return "    – %" if share != share else f"{100 * share:5.1f} %"  # NaN: no object pixels
