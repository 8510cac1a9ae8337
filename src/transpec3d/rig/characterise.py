"""Sensor characterisation in the spirit of VDI/VDE 2634 part 2, from the calibration fits.

- probing error form P_F: range of the radial residuals of a sphere fit;
- probing error size P_S: fitted minus nominal diameter;
- sphere-spacing error S_D: measured minus nominal sphere-bar centre distance;
- flatness error F: range of the signed distances of a plane fit;
- plane standard deviation (the figure the paper quotes for sensor2: 42 µm).

The guideline's acceptance procedure (fixed positions, sample counts, outlier share) is not
reproduced: the figures are taken over each fit's RANSAC inliers, all in mm. Each function
returns a plain mapping, fit for the rig file's ``residuals``.
"""

from __future__ import annotations

import numpy as np

from transpec3d.geometry.fit import PlaneFit, SphereFit
from transpec3d.rig.scale import ScaleDecision, ScaleModel, SphereBarFit


def sphere_figures(fit: SphereFit, nominal_diameter: float) -> dict[str, float]:
    """P_F, P_S, RMS and inlier count of one sphere fit."""
    return {"probing_form_mm": fit.residual_range,
            "probing_size_mm": 2.0 * fit.radius - float(nominal_diameter),
            "rms_mm": fit.rms, "inliers": fit.inlier_count}


def spheres_summary(fits: list[SphereFit], nominal_diameter: float) -> dict[str, float]:
    """Worst P_F, worst |P_S|, mean P_S and worst RMS over several sphere fits."""
    figures = [sphere_figures(f, nominal_diameter) for f in fits]
    sizes = np.array([f["probing_size_mm"] for f in figures])
    return {"count": len(figures),
            "probing_form_max_mm": max(f["probing_form_mm"] for f in figures),
            "probing_size_max_abs_mm": float(np.max(np.abs(sizes))),
            "probing_size_mean_mm": float(np.mean(sizes)),
            "rms_max_mm": max(f["rms_mm"] for f in figures)}


def plane_figures(fit: PlaneFit) -> dict[str, float]:
    """Flatness error, standard deviation, RMS and inlier count of one plane fit."""
    return {"flatness_mm": fit.residual_range, "std_mm": fit.std, "rms_mm": fit.rms,
            "inliers": fit.inlier_count}


def sphere_bar_figures(bars: list[SphereBarFit], model: ScaleModel, decision: ScaleDecision,
                       nominal_diameters) -> dict:
    """Sphere-spacing errors, per-pose scale factors, the decision whether to apply their
    mean, and the scale model across the volume."""
    spheres = [s for bar in bars for s in bar.spheres]
    return {"poses": len(bars),
            "scale_factor_mean": decision.mean,
            "scale_factor_standard_error": decision.standard_error,
            "scale_factor_applied": decision.applied,
            "spacing_error_mm": [bar.spacing_error for bar in bars],
            "spacing_error_max_abs_mm": max(abs(bar.spacing_error) for bar in bars),
            "scale_factors": [bar.scale for bar in bars],
            "scale_model": {"terms": list(model.terms), "origin_mm": model.origin.tolist(),
                            "coefficients": [float(c) for c in model.coefficients],
                            "residual_rms": model.rms},
            "spheres": spheres_summary(spheres, float(np.mean(nominal_diameters)))}
