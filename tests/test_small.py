"""``terramj.util.small``'s compiled forms of numpy's functions against numpy itself, to the
last bit (the closed loop's results must not change where they replace numpy)."""

import math

import numpy as np

from terramj.util.small import _remainder, interp_pair, segment_velocity, unwrap


def _same(a, b) -> bool:
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    return a.shape == b.shape and np.array_equal(a.view(np.int64), b.view(np.int64))


def test_remainder_and_unwrap_give_numpy_s_bits():
    rng = np.random.default_rng(0)
    x = rng.uniform(-50.0, 50.0, 20000)
    x[:9] = [0.0, -0.0, 2 * math.pi, -2 * math.pi, math.pi, -math.pi, 4 * math.pi, 1e-300, -1e-300]
    assert _same([_remainder(v, 2 * math.pi) for v in x], np.remainder(x, 2 * math.pi))
    steps = [math.pi, -math.pi, 2 * math.pi, 0.0, -0.0, 3 * math.pi]
    for k in range(4000):
        n = int(rng.integers(1, 20))
        p = [
            rng.uniform(-20.0, 20.0, n),
            np.cumsum(rng.choice(steps, n)),  # differences exactly at the boundary +-pi
            rng.normal(0.0, 3.0, n) + rng.integers(-3, 3, n) * 2 * math.pi,
            np.round(rng.uniform(-10.0, 10.0, n), 1),
        ][k % 4]
        assert _same(unwrap(p), np.unwrap(p)), p
    assert np.unwrap(np.array([0.0, 3 * math.pi]))[1] != 3 * math.pi  # the test unwraps


def test_interp_pair_and_segment_velocity_give_numpy_s_bits():
    rng = np.random.default_rng(1)
    for k in range(6000):
        n = int(rng.integers(2, 30))
        xp = np.cumsum(rng.uniform(1e-3, 2.0, n)) + rng.uniform(-5.0, 5.0)
        fx, fy = rng.normal(0.0, 10.0, n), rng.normal(0.0, 10.0, n)
        if k % 7 == 0:
            fy[:] = 3.0
        if k % 11 == 0:
            fx[2 % n] = np.inf  # numpy's other-end formula where the first gives nan
        x = float(
            [rng.uniform(xp[0] - 1, xp[-1] + 1), xp[rng.integers(n)], xp[0], xp[-1], np.nan][k % 5]
        )
        want = np.array([np.interp(x, xp, fx), np.interp(x, xp, fy)])
        assert _same(interp_pair(x, xp, fx, fy), want)
        if x != x:
            want = np.full(2, np.nan)
        elif x < xp[0] or x >= xp[-1]:
            want = np.zeros(2)
        else:
            j = int(np.searchsorted(xp, x, side="right") - 1)
            w = np.stack([fx, fy], axis=1)
            want = (w[j + 1] - w[j]) / (xp[j + 1] - xp[j])
        assert _same(segment_velocity(x, xp, fx, fy), want)
