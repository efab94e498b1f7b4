"""Kanayama et al. (1990) tracking law with a speed and yaw-rate inner loop.

Outer law on the pose error of the C.G. in the body frame (x_e, y_e, theta_e) against the
reference pose (the tracking-point reference moved back by d_o along the reference heading):
    v = v_r cos(theta_e) + K_x x_e,   omega = omega_r + v_r (K_y y_e + K_theta sin(theta_e)),
K_x = 1.0 1/s, K_y = 0.3 1/m^2, K_theta = 2.0 1/m (units as in the paper).
Inner loop: PI on (v_x, r) through E25's b (feedforward of the desired rates), no adaptation.
"""

from __future__ import annotations

import math

import numpy as np

from terramj.control.base import KinematicPI
from terramj.control.gains import Gain

__all__ = ["Kanayama"]


class Kanayama(KinematicPI):
    """Kanayama et al. (1990) pose-tracking law with PI speed and yaw-rate loops (module doc)."""

    #: ky's range reaches 10: tuned at budget 96 with at most 2, it sat at the top (1.998;
    #: docs/model.md T2). At budget 144 on the mixed training set ky reached 8.97 (0.979 of
    #: its log range, a hair inside the 2 % rule's line) and ktheta 5.66 of at most 6, and the
    #: best still fell in each of the last five generations
    #: (tuning/budget144/kanayama.at_bound.json): ky reaches 40, ktheta 12.
    GAINS = (Gain("kx", 0.2, 4.0), Gain("ky", 0.05, 40.0, log=True), Gain("ktheta", 0.5, 12.0))

    def __init__(self, kx=1.0, ky=0.3, ktheta=2.0, **kwargs):
        super().__init__(**kwargs)
        self.kx, self.ky, self.ktheta = float(kx), float(ky), float(ktheta)

    def reset_inner(self):
        super().reset_inner()
        self._heading_ref = None

    def desired_speed_and_yaw_rate(self, m):
        ref = self.reference
        v_ref = ref.velocity(m.t)
        speed = float(np.linalg.norm(v_ref))
        if speed > 1e-6:
            heading = math.atan2(v_ref[1], v_ref[0])
        else:
            heading = self._heading_ref if self._heading_ref is not None else m.heading
        ahead = ref.velocity(m.t + self.dt)
        next_heading = math.atan2(ahead[1], ahead[0]) if np.linalg.norm(ahead) > 1e-6 else heading
        omega_ref = math.remainder(next_heading - heading, 2 * math.pi) / self.dt
        self._heading_ref = heading
        d_o = self.rover.tracking_offset
        cg_ref = ref.position(m.t) - d_o * np.array([math.cos(heading), math.sin(heading)])
        c, s = math.cos(m.heading), math.sin(m.heading)
        dx, dy = cg_ref - m.position
        xe, ye = c * dx + s * dy, -s * dx + c * dy
        th = math.remainder(heading - m.heading, 2 * math.pi)
        v = speed * math.cos(th) + self.kx * xe
        w = omega_ref + speed * (self.ky * ye + self.ktheta * math.sin(th))
        return self.limited(v, w)
