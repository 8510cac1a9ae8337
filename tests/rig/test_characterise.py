import numpy as np
import pytest

from transpec3d.geometry.fit import PlaneFit, SphereFit
from transpec3d.rig.characterise import plane_figures, sphere_figures, spheres_summary


def test_figures_by_hand():
    sphere = SphereFit(np.zeros(3), 15.002, np.array([-0.03, 0.01, 0.05]), np.ones(3, bool))
    figures = sphere_figures(sphere, 30.0)
    assert figures["probing_form_mm"] == pytest.approx(0.08)
    assert figures["probing_size_mm"] == pytest.approx(0.004)
    assert figures["rms_mm"] == pytest.approx(np.sqrt((0.0009 + 0.0001 + 0.0025) / 3))
    other = SphereFit(np.zeros(3), 14.997, np.array([-0.01, 0.01]), np.ones(2, bool))
    summary = spheres_summary([sphere, other], 30.0)
    assert summary["probing_size_max_abs_mm"] == pytest.approx(0.006)
    assert summary["probing_size_mean_mm"] == pytest.approx(-0.001)
    plane = PlaneFit(np.array([0, 0, 1.0]), np.zeros(3), np.array([-0.02, 0.0, 0.04, -0.02]),
                     np.ones(4, bool))
    figures = plane_figures(plane)
    assert figures["flatness_mm"] == pytest.approx(0.06)
    assert figures["std_mm"] == pytest.approx(np.std([-0.02, 0.0, 0.04, -0.02]))
