"""Geometric path followers, the baselines a practitioner reaches for (docs/model.md K9):
pure pursuit (Coulter 1992) and Stanley (Thrun et al. 2006), adapted to a differential-drive
rover, over the same PI inner loops as Kanayama's law (``KinematicPI``).

Both steer on the path's geometry (the reference's samples near the reference point now)
and take the forward speed from the schedule: v = |p_ref'| + k_s (p_ref - P) . h, the
reference speed plus the along-heading error of the tracking point P (h the heading), so the
rover keeps to the governed clock as every other controller does.

  * pure pursuit: the goal point is the first path sample at distance L_d = max(L_min,
    k_L v) from the rear axle, ahead of the rear axle's nearest sample; with alpha its
    bearing from the heading, the curvature is kappa = 2 sin(alpha) / L_d and r = v kappa;
  * Stanley: at the front axle's nearest point on the path, with theta_p the path's heading
    and e the front axle's signed offset (left positive), the steering angle
    delta = wrap(theta_p - psi) + atan(-k_e e / (v_s + v)), clipped to +-delta_max, and
    r = v tan(delta) / L (L the wheelbase).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from terramj.control.base import KinematicPI
from terramj.control.gains import Gain
from terramj.util.small import maximum, minimum
from terramj.util.small import norm as vector_norm

__all__ = ["PurePursuit", "Stanley"]


class _PathFollower(KinematicPI):
    """Path geometry near the reference point and the schedule-keeping forward speed."""

    def __init__(self, k_speed=1.0, window=400, **kwargs):
        super().__init__(**kwargs)
        self.k_speed = float(k_speed)
        self.window = int(window)

    def _heading_vector(self, m):
        return np.array([math.cos(m.heading), math.sin(m.heading)])

    def _speed(self, m) -> float:
        ref = self.reference
        v_ref = vector_norm(ref.velocity(m.t))
        e = ref.position(m.t) - m.tracking_point(self.rover.tracking_offset)
        v = v_ref + self.k_speed * float(e @ self._heading_vector(m))
        vmax = min(self.max_speed, v_ref + self.catch_up_speed)
        return float(minimum(maximum(v, -vmax), vmax))  # np.clip's operations

    def _local_path(self, m, point):
        """(samples, index of the sample nearest ``point``) of the path around the reference
        point now (a window of samples, so that a path passing near itself cannot jump)."""
        pts = self.reference.waypoints
        here = self.reference.position(m.t)
        anchor = nearest_sample(pts, float(here[0]), float(here[1]), 0, len(pts))
        lo, hi = max(anchor - self.window, 0), min(anchor + self.window + 1, len(pts))
        return pts, nearest_sample(pts, float(point[0]), float(point[1]), lo, hi)


@numba.njit(cache=True, nogil=True)
def nearest_sample(pts, x, y, lo, hi) -> int:
    """``lo + np.argmin(np.linalg.norm(pts[lo:hi] - (x, y), axis=1))``, compiled: each
    distance as numpy's norm computes it (the square root of dx*dx + dy*dy), the first of
    equal ones, the first nan if any (numpy's argmin)."""
    best, k = np.inf, lo
    for i in range(lo, hi):
        dx, dy = pts[i, 0] - x, pts[i, 1] - y
        d = np.sqrt(dx * dx + dy * dy)
        if d != d:
            return i
        if d < best:
            best, k = d, i
    return k


@numba.njit(cache=True, nogil=True)
def first_beyond(pts, start, x, y, distance) -> int:
    """The first sample from ``start`` on at least ``distance`` from (x, y) (numpy's norm,
    as :func:`nearest_sample`), else the last: pure pursuit's goal point."""
    for i in range(start, len(pts)):
        dx, dy = pts[i, 0] - x, pts[i, 1] - y
        if np.sqrt(dx * dx + dy * dy) >= distance:
            return i
    return len(pts) - 1


class PurePursuit(_PathFollower):
    """Pure pursuit from the rear axle (module doc): L_d = max(L_min, k_L v)."""

    #: Tuned at budget 96 in lookahead_min 0.5-4 and k_speed 0.3-3, lookahead_min sat at the
    #: bottom (0.545) and k_speed near the top (2.85): both reach further (docs/model.md T2).
    #: At budget 144 on the mixed training set k_speed sat at the top of 0.3-6 (5.95,
    #: tuning/budget144/pure_pursuit.at_bound.json): it reaches 12, on a log scale as
    #: Stanley's does.
    GAINS = (
        Gain("lookahead_min", 0.1, 4.0, log=True),
        Gain("lookahead_gain", 0.2, 2.0),
        Gain("k_speed", 0.3, 12.0, log=True),
    )

    def __init__(self, lookahead_min=1.5, lookahead_gain=0.8, **kwargs):
        super().__init__(**kwargs)
        self.lookahead_min = float(lookahead_min)
        self.lookahead_gain = float(lookahead_gain)

    def desired_speed_and_yaw_rate(self, m):
        v = self._speed(m)
        h = self._heading_vector(m)
        rear = m.position - self.rover.rear_axle * h
        pts, near = self._local_path(m, rear)
        lookahead = max(self.lookahead_min, self.lookahead_gain * abs(v))
        d = pts[first_beyond(pts, near, float(rear[0]), float(rear[1]), lookahead)] - rear
        distance = vector_norm(d)
        if distance < 1e-6:
            return self.limited(v, 0.0)
        alpha = math.atan2(h[0] * d[1] - h[1] * d[0], float(h @ d))
        return self.limited(v, v * 2.0 * math.sin(alpha) / distance)


class Stanley(_PathFollower):
    """Stanley's law at the front axle (module doc)."""

    #: Tuned at budget 96 in k_cross 0.2-5 and soft_speed 0.1-2, k_cross sat at the top
    #: (4.88) and soft_speed near the bottom (0.131): both reach further. Tuned again in
    #: those, k_speed sat at the top of 0.3-3 (2.995): it reaches 10 (docs/model.md T2).
    GAINS = (
        Gain("k_cross", 0.2, 25.0, log=True),
        Gain("soft_speed", 0.02, 2.0, log=True),
        Gain("k_speed", 0.3, 10.0, log=True),
    )

    def __init__(self, k_cross=1.0, soft_speed=0.5, max_steer=1.2, **kwargs):
        super().__init__(**kwargs)
        self.k_cross = float(k_cross)
        self.soft_speed = float(soft_speed)
        self.max_steer = float(max_steer)

    def desired_speed_and_yaw_rate(self, m):
        v = self._speed(m)
        h = self._heading_vector(m)
        front = m.position + self.rover.front_axle * h
        pts, near = self._local_path(m, front)
        k = min(near, len(pts) - 2)
        if k > 0 and near == k:  # the segment on which the front axle projects
            before = pts[k] - pts[k - 1]
            if float((front - pts[k]) @ before) < 0.0:
                k -= 1
        seg = pts[k + 1] - pts[k]
        length = vector_norm(seg)
        if length < 1e-9:
            return self.limited(v, 0.0)
        tangent = seg / length
        rel = front - pts[k]
        offset = tangent[0] * rel[1] - tangent[1] * rel[0]  # left of the path: positive
        theta_p = math.atan2(tangent[1], tangent[0])
        delta = math.remainder(theta_p - m.heading, 2 * math.pi) + math.atan2(
            -self.k_cross * offset, self.soft_speed + abs(v)
        )
        delta = float(minimum(maximum(delta, -self.max_steer), self.max_steer))
        wheelbase = self.rover.front_axle + self.rover.rear_axle
        return self.limited(v, v * math.tan(delta) / wheelbase)
