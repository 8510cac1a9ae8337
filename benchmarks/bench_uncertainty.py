"""Proof that the ground truth's standard uncertainty u is right, and its budget (issue 15).

Settings (reduced to stay affordable on two shared cores): :data:`SEEDS` independent
replicates of :data:`SCENES` simulated scenes each (``scale`` :data:`SCALE`,
:data:`LIGHTINGS` lighting, the imperfect rig: the default). The true rig is built from the
simulator's configuration alone (:func:`transpec3d.sim.config.build_true_rig`): every
replicate has the same one. Replicate k is the capture of seed k — its own scenes, sensor1
noise, table stops, calibration scans and board views — calibrated (with its bootstrap,
``CalibrateParams()``) and annotated with that calibration, in this process. Its sensor1
material biases are drawn for it: the coating's, plus N(0, σ_b²) for every other material,
σ_b the standard uncertainty ``capture.yaml`` states (``sensor1.material_bias_sigma_mm``).
That is what u assumes of a bias; the default simulator applies one fixed bias per material,
at exactly σ_b and with one sign, to every capture, which no number of replicates would
average (on the lowest 30 % of u it moved the pooled coverage from 94.7 to 92.8 %). Each
replicate's calibration error is one draw shared by all its pixels, so the pooled coverage
of a group scatters with the number of replicates; its standard error from their scatter is
printed beside it. The ground truth is compared with the analytic truth on the pixels
``bench_annotate.py --accuracy`` scores (object pixels sensor1 saw, 2 px from silhouettes;
:func:`transpec3d.sim.truth_compare.scored_pixels`).

A second set annotates one scene capture (seed 0, the default biases) with the rig of each
of :data:`CHECK_SEEDS` calibration seeds (seed 0's calibration scans are those of that capture,
seed k > 0's come from ``simulate --scenes 0 --seed k``): there sensor1's noise and the
table's stops are the same for every rig, so the scatter across the rigs is the
calibration's, to check that term on its own.

Everything is cached under ``bench_out/uncertainty`` (captures, rig files, per scene and rig
the scored pixels' errors and variances, under the digests of the rig file and of the
uncertainty model's source, so that a rig calibrated again, or a changed model, is annotated
again); delete a rig file to calibrate it again, or the folder to start again. A first run
of the default settings simulates and calibrates 72 + 35 captures (about 10 s each to
calibrate); with those cached, annotating everything again took 24.5 minutes.

Prints:

- over the replicates (pooled): z = (GT - truth) / u, its std (target [0.8, 1.25]) and
  robust std (1.4826 MAD); the coverage of GT ± 1.96 u (target 93-97 %) overall, per
  material class, per decile of u and per replicate; the reliability diagram (coverage
  against nominal levels 10 ... 99 %) is written to ``bench_out/uncertainty/reliability.png``;
- each source's share of the total variance (``UncertaintyComponents.shares()``);
- on the one scene capture: the z figures with every calibration seed's rig and with the
  true rig (no calibration error; u with its sensor1 and table terms), which separate the
  model's per-point terms from its calibration term;
- the calibration term against the seeds' own scatter there: at the scored pixels every
  seed has, the variance of the error across the seeds over the mean ``var_calibration``
  (~1);
- the bootstrap's check: per rig parameter, the true rig's z-score in each seed's sample
  cloud ((true - calibrated) / std of the samples) and their RMS over the seeds (~1);
- annotate's time with the uncertainty against without (target <= 1.3x), CPU and wall,
  medians of :data:`TIMING_RUNS` interleaved runs (alone with ``--timing-only``);
- the calibrated rig's empirical error budget by component (``_error_budget.py``).

Usage: ``python benchmarks/bench_uncertainty.py [--scenes N] [--seeds N] [--check-seeds N]
[--timing-only]`` (``--seeds``: the replicates; ``--check-seeds``: the one capture's
calibration seeds).
"""

from __future__ import annotations

import argparse
import hashlib
import statistics
import sys
import time
from dataclasses import replace
from functools import reduce
from pathlib import Path

# Before NumPy loads, as every transpec3d command does (cli.main): the timing then matches
# how annotate runs
import transpec3d.pipeline._one_blas_thread  # noqa: F401, I001
import numpy as np

from _captures import OUT, ensure_capture
from _error_budget import labelled_truth, print_error_budget

SCENES = 20
#: Replicates of the proof: a group's coverage carries about ± 1-2 points from their scatter
#: at 72 (at 36 a u-decile landed at 92.9 ± 2.1 % where 72 gave 93.5 ± 1.3 %).
SEEDS = 72
#: Calibration seeds of the one-capture checks.
CHECK_SEEDS = 36
SCALE = 0.5
LIGHTINGS = 1
#: Target band of the z-score's standard deviation and of the 95 % interval's coverage.
Z_STD_TARGET = (0.8, 1.25)
COVERAGE_TARGET = (0.93, 0.97)
#: Largest ratio of annotate's time with the uncertainty to the time without.
TIME_RATIO_TARGET = 1.3
#: |GT - truth| above this is not an error u can describe: the ground truth shows another
#: surface than the truth there (px).
GROSS_ERROR_PX = 1.0
#: Scenes annotated for the timing and for the error budget, and the timing's runs.
TIMING_SCENES = 5
TIMING_RUNS = 5
BUDGET_SCENES = 3
NOMINAL_LEVELS = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 0.99)
ROOT = OUT / "uncertainty"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=SCENES)
    parser.add_argument("--seeds", type=int, default=SEEDS, help="independent replicates")
    parser.add_argument("--check-seeds", type=int, default=CHECK_SEEDS,
                        help="calibration seeds of the one-capture checks")
    parser.add_argument("--timing-only", action="store_true",
                        help="only annotate's time with the uncertainty against without")
    args = parser.parse_args(argv)
    from transpec3d.rig.rigfile import load_rig

    scenes_capture = simulated(ROOT / "scenes_seed0", args.scenes, 0)
    if args.timing_only:
        return 0 if print_timing(scenes_capture, calibrated(scenes_capture,
                                                            ROOT / "rig_seed0.yaml")) else 1
    model = _model_digest()
    replicates = {seed: replicate_records(seed, args.scenes, model)
                  for seed in range(args.seeds)}
    print(f"{args.seeds} replicates of {args.scenes} scenes (each its own scenes, noise, "
          f"material biases and calibration), scale {SCALE:g}, {LIGHTINGS} lighting, "
          "imperfect rig")
    pooled = pool(list(replicates.values()))
    ok = print_calibration_figures(pooled, replicates)
    reliability_diagram(pooled, ROOT / "reliability.png")
    truth = load_rig(scenes_capture / "truth" / "rig.yaml")
    rigs, tags = {}, {}
    for seed in range(args.check_seeds):
        capture = scenes_capture if seed == 0 else simulated(ROOT / f"calibration_seed{seed}",
                                                             0, seed)
        rig_path = ROOT / f"rig_seed{seed}.yaml"
        rigs[seed] = calibrated(capture, rig_path)
        tags[seed] = f"seed{seed}-{_digest(rig_path.read_bytes())}-{model}"
    records = {seed: scene_records(scenes_capture, rig, truth, tags[seed])
               for seed, rig in rigs.items()}
    print(f"one scene capture (seed 0) annotated with each of the {args.check_seeds} "
          "calibration seeds' rigs:")
    print_z(pool(list(records.values())), "  ")
    true_rig = replace(truth, uncertainty=_true_rig_uncertainty(scenes_capture))
    print("the same capture with the true rig (no calibration error):")
    print_z(pool([scene_records(scenes_capture, true_rig, truth, f"true-{model}")]), "  ")
    print_calibration_term_check(records)
    print_bootstrap_check(rigs, truth)
    ok &= print_timing(scenes_capture, rigs[0])
    print_error_budget(scenes_capture, rigs[0], truth, BUDGET_SCENES)
    return 0 if ok else 1


def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()[:12]


def _model_digest() -> str:
    """The digest of ``annotate/uncertainty.py``'s source: records cached under an older
    model's would show its figures, not this one's."""
    from transpec3d.annotate import uncertainty

    return _digest(Path(uncertainty.__file__).read_bytes())


def simulated(folder: Path, scenes: int, seed: int) -> Path:
    """A capture of `scenes` scenes with `seed` (the benchmark's scale and lightings),
    simulated unless an earlier run left it complete."""
    return ensure_capture(folder, scenes, LIGHTINGS, scale=SCALE, seed=seed)


def replicate_biases(seed: int) -> dict:
    """sensor1's material biases of replicate `seed` (mm, > 0 deeper): the specimens'
    coating's, plus for every other material a draw of N(0, σ_b²) with the σ_b
    ``capture.yaml`` states."""
    from transpec3d.sim.config import default_sim_config
    from transpec3d.sim.specimens import MATTE_WHITE

    s1 = default_sim_config()["sensor1"]
    coating = s1["material_bias_mm"][MATTE_WHITE.kind]
    rng = np.random.default_rng([seed, 15])
    return {kind: coating + sigma * float(rng.standard_normal())
            for kind, sigma in sorted(s1["material_bias_sigma_mm"].items())}


def replicate_records(seed: int, scenes: int, model: str) -> dict:
    """The records (:func:`scene_records`) of replicate `seed`: its capture of `scenes`
    scenes with its own material biases, annotated with its own calibration."""
    from transpec3d.rig.rigfile import load_rig

    capture = ensure_capture(ROOT / f"replicate_seed{seed}", scenes, LIGHTINGS, scale=SCALE,
                             seed=seed,
                             rig_config={"sensor1": {"material_bias_mm": replicate_biases(seed)}})
    rig_path = ROOT / f"rig_replicate{seed}_{scenes}_scenes.yaml"
    rig = calibrated(capture, rig_path)
    tag = f"replicate{seed}-{_digest(rig_path.read_bytes())}-{model}"
    return scene_records(capture, rig, load_rig(capture / "truth" / "rig.yaml"), tag)


def calibrated(capture: Path, rig_path: Path):
    """The rig calibrated from `capture` (with its bootstrap), cached in `rig_path`."""
    from transpec3d.pipeline.calibrate import calibrate_capture
    from transpec3d.rig.rigfile import load_rig

    if not rig_path.is_file():
        start = time.perf_counter()
        calibrate_capture(capture, out=rig_path)
        print(f"calibrated {capture.name} in {time.perf_counter() - start:.0f} s (once)",
              flush=True)
    return load_rig(rig_path)


def _true_rig_uncertainty(capture: Path):
    """What is known of the true rig's errors: no samples, sensor1's noise of the true rig,
    the table repeatability of ``capture.yaml``, and sensor1's material figures with each
    material's whole bias (nothing calibrated it away), from the simulator's configuration."""
    from transpec3d.rig.model import RigUncertainty, Sensor1Material
    from transpec3d.sim.config import default_sim_config

    s1, table = default_sim_config()["sensor1"], default_sim_config()["table"]
    materials = {kind: Sensor1Material(factor, abs(s1["material_bias_mm"][kind]))
                 for kind, factor in s1["material_noise_factor"].items()}
    return RigUncertainty("none", None, float(table["angle_sigma_deg"]),
                          sensor1_materials=materials)


def scene_records(capture: Path, rig, truth, tag: str) -> dict:
    """Per scored pixel of every scene annotated with `rig`: the signed error (px), u (px),
    the material code, each source's variance (px²); cached under ``bench_out``."""
    from transpec3d.capture.scenes import scene_jobs

    folder = ROOT / "records" / tag
    folder.mkdir(parents=True, exist_ok=True)
    records, pending = [], []
    for number, job in enumerate(scene_jobs(capture)):
        path = folder / f"{job.scene_id}.npz"
        cached = {}
        if path.is_file():
            with np.load(path) as data:
                cached = dict(data)
        if "pixel" in cached:  # records written before the pixels were kept are made again
            records.append(cached)
        else:
            pending.append((number, job, path))
    if pending:
        records += _annotated_records(capture, rig, truth, pending)
    return pool(records)


def _annotated_records(capture: Path, rig, truth, pending) -> list[dict]:
    from transpec3d.annotate.scene import annotate_scene
    from transpec3d.capture.scene import read_scene
    from transpec3d.capture.settings import read_capture_settings
    from transpec3d.stereo.rectify import rectification_maps

    settings = read_capture_settings(capture)
    maps = rectification_maps(rig.sensor2)
    records = []
    for number, job, path in pending:
        scene = read_scene(settings, job, None, rig.sensor2.raw_size)
        expected, materials, scored = _truth_of(capture, scene, rig, truth)
        # the material mask a data set's author draws (annotate --class-masks)
        outputs = annotate_scene(replace(scene, materials=materials.astype(np.uint8)), rig,
                                 maps=maps)
        gt = outputs.disparity0
        u = outputs.uncertainty.total()
        keep = scored & np.isfinite(gt) & np.isfinite(u)
        record = {"error": (gt[keep] - expected[keep]).astype(np.float64),
                  "u": u[keep].astype(np.float64), "material": materials[keep],
                  # the scene's number and the pixel, one integer
                  "pixel": number * keep.size + np.flatnonzero(keep)}
        for source, variance in outputs.uncertainty.variances.items():
            record[f"var_{source}"] = variance[keep]
        np.savez(path, **record)
        records.append(record)
    return records


def _truth_of(capture: Path, scene, rig, truth):
    """The analytic truth in `rig`'s rectification, its material codes and the scored
    pixels of one scene."""
    from transpec3d.sim.truth_compare import scored_pixels

    expected, labels = labelled_truth(capture, scene, rig, truth)
    scored = scored_pixels(expected, labels["instances"], labels["materials"],
                           labels["seen"] > 0)
    return expected, labels["materials"], scored


def pool(records: list[dict]) -> dict:
    """The records' arrays concatenated key by key (the keys all records share)."""
    keys = set.intersection(*(set(record) for record in records))
    return {key: np.concatenate([record[key] for record in records]) for key in keys}


def z_figures(record: dict) -> tuple[float, float, float]:
    """std and robust std (1.4826 MAD) of z = error / u, and the 95 % coverage."""
    z = record["error"] / record["u"]
    robust = 1.4826 * float(np.median(np.abs(z - np.median(z))))
    return float(np.std(z)), robust, float(np.mean(np.abs(z) <= 1.96))


def print_z(record: dict, indent: str) -> None:
    std, robust, coverage = z_figures(record)
    error = np.abs(record["error"])
    print(f"{indent}{len(error)} px: |err| median {np.median(error):.4f} / p95 "
          f"{np.quantile(error, 0.95):.4f} px; u median {np.median(record['u']):.4f} / p95 "
          f"{np.quantile(record['u'], 0.95):.4f} px; z std {std:.2f}, robust std "
          f"{robust:.2f}; 95 % coverage {100 * coverage:.1f} %")
    gross = error > GROSS_ERROR_PX
    kept = {key: value[~gross] for key, value in record.items()}
    print(f"{indent}gross errors (|err| > {GROSS_ERROR_PX:g} px: another surface than the "
          f"truth's) {int(gross.sum())} px ({100 * gross.mean():.3f} %); without them z std "
          f"{z_figures(kept)[0]:.2f}")
    print(f"{indent}variance shares: " + ", ".join(
        f"{name} {share:.2f}" for name, share in variance_shares(record).items()))
    if "var_occlusion_edge" in record:
        # a few pixels beside edges hold bounds of whole pixels, which swamp the sums
        away = record["var_occlusion_edge"] == 0
        print(f"{indent}off the {int((~away).sum())} occlusion-edge pixels: " + ", ".join(
            f"{name} {share:.2f}" for name, share in variance_shares(
                {key: value[away] for key, value in record.items()}).items()
            if name != "occlusion_edge"))


def variance_shares(record: dict) -> dict:
    """Each source's share of the variance summed over the pixels (as
    ``UncertaintyComponents.shares()`` over these pixels)."""
    totals = {key[4:]: float(record[key].sum()) for key in sorted(record)
              if key.startswith("var_")}
    grand = sum(totals.values())
    return {name: value / grand for name, value in totals.items()} if grand else {}


def print_calibration_figures(pooled: dict, records: dict) -> bool:
    from transpec3d.dataset.materials import MATERIAL_CODES

    print("the replicates pooled (each with its own calibration):")
    print_z(pooled, "  ")
    std, robust, coverage = z_figures(pooled)
    low, high = COVERAGE_TARGET
    ok = Z_STD_TARGET[0] <= std <= Z_STD_TARGET[1] and low <= coverage <= high
    print(f"  targets: z std in {list(Z_STD_TARGET)}, coverage {100 * low:g}-{100 * high:g} %"
          f"  {'ok' if ok else 'MISSED'}")
    edges = np.quantile(pooled["u"], np.linspace(0, 1, 11))

    def decile(record):
        return np.clip(np.searchsorted(edges, record["u"], side="right") - 1, 0, 9)

    groups = [("material " + MATERIAL_CODES.get(int(code), str(code)),
               lambda record, code=code: record["material"] == code)
              for code in np.unique(pooled["material"])]
    groups += [(f"u decile {k + 1} ({edges[k]:.4f}-{edges[k + 1]:.4f} px)",
                lambda record, k=k: decile(record) == k) for k in range(10)]
    print(f"  per group (± the standard error from the {len(records)} replicates' scatter: "
          "each one's calibration error is one draw shared by its pixels):")
    for name, select in groups:
        mask = select(pooled)
        std, robust, coverage = z_figures({key: value[mask] for key, value in pooled.items()})
        within = low <= coverage <= high
        ok &= within
        print(f"    {name:34s} {int(mask.sum()):8d} px  z std {std:5.2f}  robust {robust:5.2f}"
              f"  coverage {100 * coverage:5.1f} ± {100 * seed_standard_error(records, select):.1f}"
              f" %  {'ok' if within else 'MISSED'}")
    for seed, record in records.items():
        if not record["error"].size:
            print(f"    replicate {seed}: no scored pixels")
            continue
        std, robust, coverage = z_figures(record)
        error = np.abs(record["error"])
        print(f"    replicate {seed}: |err| median {np.median(error):.4f} / p95 "
              f"{np.quantile(error, 0.95):.4f} px, z std {std:.2f}, robust {robust:.2f}, "
              f"coverage {100 * coverage:.1f} %")
    return ok


def seed_standard_error(records: dict, select) -> float:
    """Standard error of a group's pooled coverage with the replicates as the independent
    draws: the pixel-weighted scatter of their own coverages (the clustered standard error of
    a ratio; 0 below two seeds with pixels in the group)."""
    counts, coverages = [], []
    for record in records.values():
        mask = select(record)
        if mask.any():
            counts.append(mask.sum())
            coverages.append(z_figures({key: record[key][mask] for key in ("error", "u")})[2])
    if len(counts) < 2:
        return 0.0
    weights = np.asarray(counts, float) / np.sum(counts)
    coverages = np.asarray(coverages)
    spread = weights * (coverages - weights @ coverages)
    return float(np.sqrt(len(counts) / (len(counts) - 1) * np.sum(spread**2)))


def reliability_diagram(record: dict, path: Path) -> None:
    """Coverage of GT ± k(p) u against the nominal level p, as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from scipy.stats import norm

    z = np.abs(record["error"] / record["u"])
    levels = np.asarray(NOMINAL_LEVELS)
    coverage = [float(np.mean(z <= norm.ppf(0.5 + level / 2))) for level in levels]
    figure, axes = plt.subplots(figsize=(4.5, 4.5))
    axes.plot([0, 1], [0, 1], color="0.6", lw=1, label="ideal")
    axes.plot(levels, coverage, "o-", label="GT ± k u")
    axes.set(xlabel="nominal level", ylabel="coverage", xlim=(0, 1), ylim=(0, 1),
             title="reliability of u (calibrated rigs)")
    axes.legend(loc="upper left")
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)
    print(f"  reliability diagram: {path}  (coverage at " + ", ".join(
        f"{100 * level:g} %: {100 * value:.1f}" for level, value in zip(levels, coverage,
                                                                        strict=True)) + ")")


def print_calibration_term_check(records: dict) -> None:
    """The variance of the error across the seeds against the mean ``var_calibration``, at
    the scored pixels every seed has: one scene capture, so sensor1's noise and the table's
    stops are the same for every seed (to the sub-pixel shifts between their
    rectifications), and what varies is the calibration; overall and per quintile of the
    term. Pixels by an occlusion edge in any seed are left out: they show either surface."""
    if len(records) < 3:
        return
    common = reduce(np.intersect1d, [record["pixel"] for record in records.values()])
    errors, predicted, edge = [], [], np.zeros(len(common), bool)
    for record in records.values():
        order = np.argsort(record["pixel"])
        at = order[np.searchsorted(record["pixel"], common, sorter=order)]
        errors.append(record["error"][at])
        predicted.append(record["var_calibration"][at])
        edge |= record["var_occlusion_edge"][at] > 0
    scatter = np.var(errors, axis=0, ddof=1)[~edge]
    predicted = np.mean(predicted, axis=0)[~edge]
    edges = np.quantile(predicted, np.linspace(0, 1, 6))
    quintile = np.clip(np.searchsorted(edges, predicted, side="right") - 1, 0, 4)
    ratios = [scatter[quintile == k].sum() / predicted[quintile == k].sum() for k in range(5)]
    # the seeds are the draws: a variance of n of them is itself off by √(2 / (n - 1))
    print(f"calibration term against the {len(records)} seeds' scatter ({len(scatter)} px): "
          f"variance across the seeds / mean var_calibration {scatter.sum() / predicted.sum():.2f}"
          f" (±{np.sqrt(2 / (len(records) - 1)):.2f} for a right term); per quintile of the "
          f"term ({', '.join(f'{np.sqrt(e):.4f}' for e in edges)} px) "
          + " ".join(f"{ratio:.2f}" for ratio in ratios))


def _parameters(rig_like) -> dict:
    """The parameters the bootstrap check compares, of a Rig or a RigSample."""
    raw = (rig_like.sensor2_raw if hasattr(rig_like, "sensor2_raw") else
           tuple(getattr(rig_like.sensor2, name) for name in ("K1", "D1", "K2", "D2", "R",
                                                              "T")))
    K1, _, K2, _, _, T = (np.asarray(value, dtype=float) for value in raw)
    T_wcs_to_gt, T_wcs_to_s = (np.asarray(m, dtype=float) for m in (rig_like.T_wcs_to_gt,
                                                                     rig_like.T_wcs_to_s))
    direction = np.asarray(rig_like.axis.direction, dtype=float)
    # a point of the axis is any of its points: compare where it meets the wcs plane z = 0
    point = np.asarray(rig_like.axis.point, dtype=float)
    point = point - point[2] / direction[2] * direction
    values = {"fx1": K1[0, 0], "cx1": K1[0, 2], "cy1": K1[1, 2], "cx2": K2[0, 2],
              "cy2": K2[1, 2], "baseline": np.linalg.norm(T),
              "axis_dir_x": direction[0], "axis_dir_y": direction[1],
              "axis_pt_x": point[0], "axis_pt_y": point[1],
              "delta_alpha": rig_like.delta_alpha_deg}
    for name, matrix in (("gt", T_wcs_to_gt), ("s", T_wcs_to_s)):
        for axis, value in zip("xyz", matrix[:3, 3], strict=True):
            values[f"wcs_{name}_{axis}"] = value
    return {key: float(value) for key, value in values.items()}


def print_bootstrap_check(rigs: dict, truth) -> None:
    """Per parameter, (true - calibrated) / std(samples) per seed and its RMS."""
    true = _parameters(truth)
    z = {key: [] for key in true}
    for rig in rigs.values():
        samples = rig.uncertainty.samples if rig.uncertainty else ()
        if len(samples) < 2:
            continue
        nominal = _parameters(rig)
        cloud = [_parameters(sample) for sample in samples]
        for key in true:
            spread = np.std([c[key] for c in cloud], ddof=1)
            z[key].append((true[key] - nominal[key]) / spread if spread > 0 else np.nan)
    print("bootstrap check: the true rig's z-score in each seed's sample cloud (RMS over seeds):")
    rows = [f"{key} {np.sqrt(np.nanmean(np.square(values))):.2f} "
            f"[{' '.join(f'{v:+.1f}' for v in values)}]" for key, values in z.items() if values]
    for start in range(0, len(rows), 3):
        print("    " + "; ".join(rows[start:start + 3]))


def print_timing(capture: Path, rig) -> bool:
    """Annotate's time on :data:`TIMING_SCENES` scenes with and without the uncertainty."""
    from transpec3d.annotate.params import AnnotateParams
    from transpec3d.annotate.scene import annotate_scene
    from transpec3d.capture.scene import read_scene
    from transpec3d.capture.scenes import scene_jobs
    from transpec3d.capture.settings import read_capture_settings
    from transpec3d.stereo.rectify import rectification_maps

    settings = read_capture_settings(capture)
    maps = rectification_maps(rig.sensor2)
    scenes = [read_scene(settings, job, None, rig.sensor2.raw_size)
              for job in scene_jobs(capture)[:TIMING_SCENES]]
    annotate_scene(scenes[0], rig, AnnotateParams(), maps=maps)  # caches and kernels warm
    seconds = {(clock, with_uncertainty): [] for clock in ("CPU", "wall")
               for with_uncertainty in (False, True)}
    for _ in range(TIMING_RUNS):  # interleaved: both see the same load of the machine
        for with_uncertainty in (False, True):
            params = AnnotateParams(uncertainty=with_uncertainty)
            cpu, wall = time.process_time(), time.perf_counter()
            for scene in scenes:
                annotate_scene(scene, rig, params, maps=maps)
            seconds["CPU", with_uncertainty].append(time.process_time() - cpu)
            seconds["wall", with_uncertainty].append(time.perf_counter() - wall)
    ok = True
    for clock in ("CPU", "wall"):
        without, with_ = (statistics.median(seconds[clock, flag]) for flag in (False, True))
        ratio = with_ / without
        ok &= ratio <= TIME_RATIO_TARGET
        print(f"annotate {clock} time, {TIMING_SCENES} scenes, median of {TIMING_RUNS}: "
              f"{without:.2f} s without, {with_:.2f} s with the uncertainty: {ratio:.2f}x "
              f"(target <= {TIME_RATIO_TARGET})  {'ok' if ratio <= TIME_RATIO_TARGET else 'SLOW'}")
    return ok


if __name__ == "__main__":
    sys.exit(main())
