"""Make the README figure of the virtual rig: SGBM on a diffuse and on a transparent scene.

For each scene (from :func:`transpec3d.sim.generator.single_kind_scene`, full resolution,
one lighting) it shows the rectified left image, the analytic truth disparity and OpenCV
StereoSGBM's disparity, cropped to the objects, with bad-2 and the share of empty pixels
(on the objects) in the titles. Writes ``docs/images/virtual_rig.png`` and prints the
figures.

Usage: ``python benchmarks/make_readme_figure.py [--scale F] [--out PATH]``.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from transpec3d.sim.config import build_true_rig, default_sim_config  # noqa: E402
from transpec3d.sim.generator import single_kind_scene  # noqa: E402
from transpec3d.sim.render import emitter_positions, render_stereo_raw  # noqa: E402
from transpec3d.sim.trace import pack_scene  # noqa: E402
from transpec3d.sim.truth import scene_truth  # noqa: E402
from transpec3d.stereo.matching import compute_disparity  # noqa: E402
from transpec3d.stereo.rectify import rectify_pair  # noqa: E402

OUT = Path(__file__).resolve().parents[1] / "docs" / "images" / "virtual_rig.png"
MARGIN_PX = 60


def scene_panels(kind: str, config: dict, rig) -> dict:
    """Rectified left image, truth and SGBM disparity of one scene, cropped, with scores."""
    scene = single_kind_scene(kind, np.random.default_rng(3), config, rig)
    packed = pack_scene(scene, scene.table_angle_deg, rig)
    (left, right), = render_stereo_raw(packed, rig,
                                       emitter_positions(1, rig, np.random.default_rng(4)),
                                       rng=np.random.default_rng(0))
    truth = scene_truth(packed, rig)
    low = math.floor(np.nanmin(truth.disp0)) - 4
    count = 16 * math.ceil((np.nanmax(truth.disp0) + 4 - low) / 16)
    left_rect, right_rect = rectify_pair(rig.sensor2, left, right)
    estimate = compute_disparity(left_rect, right_rect, "sgbm", low, count)
    on_objects = truth.instances > 0
    valid = np.isfinite(truth.disp0)
    scored = valid & on_objects
    matched = scored & np.isfinite(estimate)
    bad = np.abs(estimate - truth.disp0) > 2.0
    rows, cols = np.nonzero(on_objects)
    height, width = on_objects.shape
    crop = (slice(max(rows.min() - MARGIN_PX, 0), min(rows.max() + MARGIN_PX, height)),
            slice(max(cols.min() - MARGIN_PX, 0), min(cols.max() + MARGIN_PX, width)))
    both = valid & np.isfinite(estimate)
    return {"kind": kind, "image": left_rect[crop], "truth": truth.disp0[crop],
            "sgbm": estimate[crop],
            "bad2_all": 100.0 * np.mean(bad[both]),
            "bad2_objects": 100.0 * np.mean(bad[matched]) if matched.any() else float("nan"),
            "empty_objects": 100.0 * (1.0 - matched.sum() / scored.sum())}


def draw(panels: list[dict], path: Path) -> None:
    figure, axes = plt.subplots(len(panels), 3, figsize=(10.5, 2.9 * len(panels)),
                                layout="constrained")
    for row, panel in zip(axes, panels, strict=True):
        vmin, vmax = np.nanpercentile(panel["truth"], [1, 99])
        cmap = plt.get_cmap("turbo").with_extremes(bad="black")
        row[0].imshow(panel["image"], cmap="gray", vmin=0, vmax=255)
        row[0].set_title(f"{panel['kind']} scene: rectified left image", fontsize=9)
        row[1].imshow(panel["truth"], cmap=cmap, vmin=vmin, vmax=vmax)
        row[1].set_title("analytic truth disparity", fontsize=9)
        shown = row[2].imshow(panel["sgbm"], cmap=cmap, vmin=vmin, vmax=vmax)
        row[2].set_title(f"StereoSGBM (objects: bad-2 {panel['bad2_objects']:.0f} %, "
                         f"empty {panel['empty_objects']:.0f} %)", fontsize=9)
        figure.colorbar(shown, ax=row[2], shrink=0.8, label="px")
        for axis in row:
            axis.set_axis_off()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=90)
    plt.close(figure)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scale", type=float, default=1.0)
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args(argv)
    config = default_sim_config()
    rig = build_true_rig(config, args.scale)
    panels = [scene_panels(kind, config, rig) for kind in ("diffuse", "transparent")]
    draw(panels, args.out)
    for panel in panels:
        print(f"{panel['kind']:>11}: bad-2 {panel['bad2_all']:5.2f} % where truth and SGBM "
              f"are valid; on the objects bad-2 {panel['bad2_objects']:5.1f} %, "
              f"empty {panel['empty_objects']:5.1f} %")
    print(f"wrote {args.out} ({args.out.stat().st_size / 1024:.0f} KB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
