"""K10's QP data at one control step, compiled: the state targets over the horizon, the
linearization points, the model's drift and Jacobian there, and the constraint values,
bounds and linear cost (:class:`terramj.control.mpc.MPCFollower` solves it with OSQP).

Each function is numpy's expressions of :mod:`terramj.control.mpc` written out element by
element in numpy's order, with numpy's and Python's choices (``np.remainder``, ``np.interp``,
``np.unwrap``, ``math.remainder``, ``np.clip``, ``np.where``), so the same bits
(``tests/test_control_arithmetic.py`` compares them with numpy's expressions). The one
contraction of the offsets (``np.einsum``, whose SIMD order is numpy's own) stays numpy's.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from terramj.util.small import _interp, _remainder, _unwrap, np_maximum, np_minimum

__all__ = ["ieee_remainder", "targets", "linearization_points", "drift_and_jacobian", "bounds"]

NZ, NU = 5, 2  # state and input sizes


@numba.njit(cache=True, nogil=True)
def ieee_remainder(x: float, y: float) -> float:
    """``math.remainder(x, y)`` of finite x and y > 0: x - n y with n the integer nearest
    x / y, an even one on a tie; exact (fmod is exact, and so is the one subtraction of y
    from a remainder within (y / 2, y) by Sterbenz's lemma), so any correct one gives its
    bits; a zero keeps x's sign."""
    r = np.fmod(x, y)
    twice = 2.0 * abs(r)
    if twice > y or (twice == y and abs(np.fmod(x, 2.0 * y)) >= y):  # nearer the next n
        r = r - y if r > 0.0 else r + y
    return r


@numba.njit(cache=True, nogil=True)
def targets(p_ref, heading, h, N):
    """``MPCFollower._targets``: (N, NZ) state targets from the reference's positions
    ``p_ref`` (N + 2, 2) at the horizon's times, relative to the tracking point: positions,
    the heading of each step (unwrapped about the rover's ``heading``; held over steps
    shorter than 1 um) and the speed."""
    d = np.empty((N + 1, 2))
    step_len = np.empty(N + 1)
    for k in range(N + 1):
        d[k, 0] = p_ref[k + 1, 0] - p_ref[k, 0]
        d[k, 1] = p_ref[k + 1, 1] - p_ref[k, 1]
        step_len[k] = math.sqrt(d[k, 0] * d[k, 0] + d[k, 1] * d[k, 1])
    psi = np.empty(N + 1)
    last = heading
    for k in range(N + 1):
        if step_len[k] > 1e-6:
            last = heading + ieee_remainder(math.atan2(d[k, 1], d[k, 0]) - heading, 2 * math.pi)
        psi[k] = last
    psi_ref = np.empty(N + 1)
    _unwrap(psi, psi_ref)
    target = np.zeros((N, NZ))
    for k in range(N):
        target[k, 0] = p_ref[k + 1, 0]
        target[k, 1] = p_ref[k + 1, 1]
        target[k, 2] = psi_ref[k + 1]
        target[k, 3] = step_len[k + 1] / h
    return target


@numba.njit(cache=True, nogil=True)
def linearization_points(z0, origin, times, heading, t_prev, z_prev, N, h):
    """``MPCFollower._linearization_points`` with a last prediction ``z_prev`` (N + 1, NZ)
    made at ``t_prev``: it interpolated at this horizon's times, relative to ``origin``, the
    first row the state now, the headings unwrapped about the rover's."""
    tp = np.empty(N + 1)
    for k in range(N + 1):
        tp[k] = t_prev + h * float(k)
    zbar = np.empty((N, NZ))
    for k in range(N):
        x = times[k]
        if x != x:
            j = 0  # a nan time: np.interp gives nan
        elif x > tp[N]:
            j = N + 1
        elif x < tp[0]:
            j = -1
        else:
            j = np.searchsorted(tp, x, side="right") - 1
        for c in range(NZ):
            zbar[k, c] = x if x != x else _interp(x, tp, z_prev[:, c], j)
        zbar[k, 0] -= origin[0]
        zbar[k, 1] -= origin[1]
    zbar[0, :] = z0
    wrapped = np.empty(N)
    for k in range(N):
        wrapped[k] = _remainder(zbar[k, 2] - heading + math.pi, 2 * math.pi) - math.pi
    unwrapped = np.empty(N)
    _unwrap(wrapped, unwrapped)
    for k in range(N):
        zbar[k, 2] = heading + unwrapped[k]
    return zbar


@numba.njit(cache=True, nogil=True)
def drift_and_jacobian(zbar, D, k_drift, d1, d2):
    """``MPCFollower._drift`` and ``_jacobian`` at each row of ``zbar``: f (n, NZ) without
    the inputs and the disturbance, and d f / d z (n, NZ, NZ); D = d + d_o, k_drift = m d
    R^2, d1 and d2 E25's denominators."""
    n = zbar.shape[0]
    f = np.empty((n, NZ))
    J = np.zeros((n, NZ, NZ))
    for i in range(n):
        psi, v, r = zbar[i, 2], zbar[i, 3], zbar[i, 4]
        c, s = math.cos(psi), math.sin(psi)
        f[i, 0] = c * v - D * s * r
        f[i, 1] = s * v + D * c * r
        f[i, 2] = r
        f[i, 3] = k_drift * r * r / d2
        f[i, 4] = -k_drift * v * r / d1
        J[i, 0, 2], J[i, 0, 3], J[i, 0, 4] = -s * v - D * c * r, c, -D * s
        J[i, 1, 2], J[i, 1, 3], J[i, 1, 4] = c * v - D * s * r, s, D * c
        J[i, 2, 4] = 1.0
        J[i, 3, 4] = 2 * k_drift * r / d2
        J[i, 4, 3], J[i, 4, 4] = -k_drift * r / d1, -k_drift * v / d1
    return f, J


@numba.njit(cache=True, nogil=True)
def constraint_values(J, h, fixed, a_entries, a_index, emf_entries, emf_wheel, emf_factor,
                      dir_entries, dir_wheel, emf_gain, direction):  # fmt: skip
    """The constraint matrix's values in the entries' order (``MPCFollower._constraints``):
    -(I + h A_k) on the dynamics, the predicted back EMF's gain, the travel directions."""
    values = fixed.copy()
    for n in range(a_entries.shape[0]):
        k, j, c = a_index[n, 0], a_index[n, 1], a_index[n, 2]
        values[a_entries[n]] = -((1.0 if j == c else 0.0) + h * J[k, j, c])
    for n in range(emf_entries.shape[0]):
        values[emf_entries[n]] = emf_gain[emf_wheel[n]] * emf_factor[n]
    for n in range(dir_entries.shape[0]):
        values[dir_entries[n]] = direction[dir_wheel[n]]
    return values


@numba.njit(cache=True, nogil=True)
def slip_gain(omega0, v_wheel, radius, kemf):
    """The motor line's back-EMF gain per driven wheel at its measured slip, clipped to
    [0, 0.8]: k_e eta / (R (1 - s))."""
    gain = np.empty(2)
    for i in range(2):
        rim = radius * omega0[i]
        slip = 1.0 - v_wheel[i] / (rim if abs(rim) > 1e-6 else 1e-6)
        slip = np_minimum(np_maximum(slip, 0.0), 0.8)
        gain[i] = kemf / (radius * (1.0 - slip))
    return gain


@numba.njit(cache=True, nogil=True)
def bounds(lo_template, hi_template, offset, N, Ts, kemf, omega0, differential, cap):
    """The rows' bounds (``MPCFollower._constraints``): the dynamics' offsets (equalities),
    the first step's motor lines at the measured spin, the differential's limit and K1's
    traction caps, over the template's fixed ones."""
    lo, hi = lo_template.copy(), hi_template.copy()
    base = N * NZ
    for k in range(N):
        for j in range(NZ):
            lo[k * NZ + j] = offset[k, j]
            hi[k * NZ + j] = offset[k, j]
    for i in range(2):
        lo[base + i] = -Ts - kemf * omega0[i]
        hi[base + i] = Ts - kemf * omega0[i]
    for k in range(N):
        r0 = base + 5 * k
        lo[r0 + 2], hi[r0 + 2] = -differential, differential
        hi[r0 + 3], hi[r0 + 4] = cap[0], cap[1]
    return lo, hi
