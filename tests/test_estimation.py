"""Online estimators on synthetic data with known parameters, and in the closed loop."""

import numpy as np
import pytest

from terramj.control import Measurement
from terramj.physics.soil import PRESETS
from terramj.physics.terramechanics import static_sinkage, wheel_forces
from terramj.vehicle.estimation import DisturbanceEstimator, SoilEstimator, wheel_loads
from terramj.vehicle.rover import ROVER


def _synthetic(soil, slip, speed=2.0, force=(0.0, 0.0)):
    """Steady straight driving: consistent sinkage, wheel speeds, motor torques, IMU."""
    m0 = Measurement(
        t=0.0,
        position=np.zeros(2),
        heading=0.0,
        velocity=np.array([speed, 0.0]),
        yaw_rate=0.0,
        wheel_speed=np.zeros(4),
        motor_torque=np.zeros(2),
        sinkage=np.zeros(4),
        acceleration=np.zeros(2),
    )
    loads = wheel_loads(m0)
    slips = np.array([slip, slip, -0.04, -0.04])
    h = np.array([static_sinkage(soil, ROVER.wheel, w, s) for w, s in zip(loads, slips)])
    f = wheel_forces(soil, ROVER.wheel, h, slips)
    rim = np.where(slips >= 0, speed / (1 - slips), speed * (1 + slips))
    accel = (f.fx.sum() + force[0]) / ROVER.mass, (f.fy.sum() + force[1]) / ROVER.mass
    return Measurement(
        t=0.0,
        position=np.zeros(2),
        heading=0.0,
        velocity=np.array([speed, 0.0]),
        yaw_rate=0.0,
        wheel_speed=rim / ROVER.wheel_radius,
        motor_torque=f.torque[:2] / ROVER.gear_ratio,
        sinkage=h,
        acceleration=np.array(accel),
    )


@pytest.mark.parametrize("n,c", [(1.1, 204.0), (0.8, 1500.0), (1.5, 800.0)])
def test_soil_estimator_recovers_n_and_c_on_synthetic_data(n, c):
    truth = PRESETS["seed_sand"].replace(n=n, c=c)
    est = SoilEstimator(truth.replace(n=1.0, c=500.0))  # the survey prior: n, c unknown
    for k in range(300):
        est.update(_synthetic(truth, slip=0.2 + 0.2 * np.sin(0.05 * k)))
    assert est.n == pytest.approx(n, rel=0.01)
    assert est.c == pytest.approx(c, rel=0.1)


def test_disturbance_estimator_recovers_a_known_force():
    soil = PRESETS["seed_sand"]
    est = SoilEstimator(soil)
    est.theta[:] = (soil.n, soil.c)
    dist = DisturbanceEstimator(est)
    force = np.array([0.0, 120.0])
    for _ in range(100):
        out = dist.update(_synthetic(soil, 0.3, force=force))
    np.testing.assert_allclose(out, force, atol=1.0)


@pytest.mark.slow
def test_estimates_in_the_closed_loop(closed_loop):
    est = closed_loop.metrics["estimates"]
    assert est["n"]["final"] == pytest.approx(est["n"]["true"], rel=0.05)
    # n converges within 5 s of the start: within 5 % from then on, but for brief
    # excursions while the push shoves the rover about (at most 1 % of the samples)
    log = closed_loop.log
    off = np.abs(log["n_hat"] / est["n"]["true"] - 1) > 0.05
    after = log["t"] >= 5.0
    assert off[after].mean() < 0.01
    # the README: within +-10 % of the peak force on 97.5-97.6 % of the samples (seeds 0-4)
    assert est["disturbance_band_fraction"] >= 0.95
