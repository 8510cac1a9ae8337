import numpy as np
import pytest

from transpec3d.errors import TranspecError
from transpec3d.rig.scale import decide_scale, fit_scale_model, fit_sphere_bar

import synthetic_rig as synthetic


def test_scale_factor_from_a_sphere_bar():
    rig = synthetic.TrueRig(sensor2_scale=1.0005)
    points = rig.scan_sphere_bar([10.0, 5.0, 470.0], [1.0, 0.1, 0.3], np.random.default_rng(2))
    bar = fit_sphere_bar(points, synthetic.BAR["distance_mm"], synthetic.BAR["diameters_mm"],
                         fit_threshold=0.1)
    print(f"bar: scale {bar.scale:.7f} (true 1.0005), spacing error "
          f"{1000 * bar.spacing_error:.1f} µm")
    # About 2500 points per 15 mm sphere: each centre is good to ~2 µm, the distance to ~4.
    assert bar.scale == pytest.approx(1.0005, abs=4e-5)
    assert bar.spacing_error == pytest.approx(synthetic.BAR["distance_mm"] * (1 / 1.0005 - 1),
                                              abs=0.004)
    with pytest.raises(TranspecError, match="of the 2 bar spheres"):
        fit_sphere_bar(points[points[:, 0] < 10.0], synthetic.BAR["distance_mm"],
                       synthetic.BAR["diameters_mm"], fit_threshold=0.1)


def test_scale_model_grows_with_the_poses():
    positions = np.array([[0.0, 0, 400], [10, 5, 450], [-20, 0, 500], [5, -30, 550],
                          [40, 20, 600], [-30, 25, 480]])
    exact = 1.0 + 1e-6 * positions[:, 2] - 2e-7 * positions[:, 0] + 3e-7 * positions[:, 1]
    model = fit_scale_model(positions, exact)
    assert model.terms == ("1", "x", "y", "z") and model.rms < 1e-12
    # Coefficients about the mean position of the poses.
    at_origin = 1.0 + np.array([1e-6, -2e-7, 3e-7]) @ positions.mean(axis=0)[[2, 0, 1]]
    np.testing.assert_allclose(model.coefficients, [at_origin, -2e-7, 3e-7, 1e-6], atol=1e-12)
    np.testing.assert_allclose(model.predict([0.0, 0.0, 1000.0]), [1.001], atol=1e-12)
    depth = fit_scale_model(positions[:3], 1.0 + 1e-6 * positions[:3, 2])
    assert depth.terms == ("1", "z") and depth.rms < 1e-12
    constant = fit_scale_model(positions[:2], [1.0002, 1.0004])
    assert constant.terms == ("1",) and constant.coefficients[0] == pytest.approx(1.0003)
    assert constant.rms == pytest.approx(1e-4)


def test_scale_decision():
    noisy_one = [0.99989, 1.00007, 0.99996, 0.99997]  # the mean is within noise of 1
    auto = decide_scale(noisy_one)
    assert not auto.applied and auto.factor == 1.0
    assert auto.mean == pytest.approx(0.9999725) and auto.standard_error == pytest.approx(
        np.std(noisy_one, ddof=1) / 2)
    assert decide_scale(noisy_one, "always").factor == pytest.approx(0.9999725)
    real = decide_scale([1.00039, 1.00042, 1.00041])
    assert real.applied and real.factor == pytest.approx(1.0004067, abs=1e-7)
    assert decide_scale([1.0003]).applied  # one pose: its noise is unknown
    assert not decide_scale([1.0003], "never").applied
    with pytest.raises(TranspecError, match="scale policy"):
        decide_scale([1.0], "sometimes")


def test_auto_scale_decision_false_alarms_at_the_rate_of_three_sigma():
    # four poses of a sensor without scale error: three standard errors, each estimated
    # from the four poses themselves, are exceeded in 5.8 % of captures (Student's t with 3
    # degrees of freedom); the decision must hold the rate of a normal's 3 sigma, 0.27 %
    rng = np.random.default_rng(11)
    poses = 1.0 + 2e-5 * rng.standard_normal((20000, 4))
    applied = np.mean([decide_scale(factors).applied for factors in poses])
    assert 0.001 < applied < 0.005
    # replicate 45's case: four poses whose mean is 3.3 standard errors (1e-5) below 1
    spread = np.array([-1.5, 0.5, -0.5, 1.5])
    decision = decide_scale(1.0 - 3.3e-5 + 2e-5 * spread / np.std(spread, ddof=1))
    assert abs(decision.mean - 1) / decision.standard_error == pytest.approx(3.3)
    assert not decision.applied
