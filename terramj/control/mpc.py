"""Model-predictive path follower (docs/model.md K10): a linear time-varying MPC on E15/E25's
rover model with the motor and traction limits as constraints, solved by OSQP at every
control step.

State z = (P_x, P_y, psi, v_x, r): the tracking point P (d_o ahead of the C.G.), heading,
forward speed and yaw rate; input u = (T_l, T_r), the rear motor torques (N m at the motor).
The model is K2/K3's, continuous in time:

  P' = M(psi) [v_x, r],  M = [[cos psi, -D sin psi], [sin psi, D cos psi]],  D = d + d_o,
  psi' = r,  v_x' = a_v(v_x, r) + b_v (T_l + T_r) + f_v,  r' = a_r(v_x, r) + b_r (T_r - T_l) + f_r,

with f = (f_v, f_r) the lumped soil resistance and disturbance, estimated offset-free as the
low-pass filtered (``disturbance_filter`` s) part of the measured accelerations that the
model with the measured motor torques leaves unexplained. Over N steps of h s (explicit
Euler), linearized about the previous solution's predicted states (the first time, the
present state held), the QP minimizes

  sum_k=1..N  q_p |P_k - p_ref(t + k h)|^2 + q_psi (psi_k - psi_ref,k)^2 + q_v (v_k - v_ref,k)^2
  + sum_k=0..N-1  r_u |u_k / T_s|^2 + r_du |(u_k - u_k-1) / T_s|^2

(psi_ref, v_ref from the reference's positions at the horizon's times, u_-1 the last
command) subject to, at every step k:

  * the motor line: -T_s <= T_i + k_e eta omega_i <= T_s, with omega_i the wheel's spin rate
    (measured at k = 0; predicted (v_x -+ e r) / (R (1 - s_i)) at the measured slip s_i later);
  * one stall torque of differential: |T_r - T_l| <= T_s (K8's allocation), up to two at
    rest (K12's pivot share at the measured speed, held over the horizon);
  * traction (K1): a driving wheel's torque at most the cap K1 gives now, held over the
    horizon.

The first input is applied; the solve time of every step is kept (``solve_times``, s).
"""

from __future__ import annotations

import time

import numpy as np
import osqp
import scipy.sparse as sp

from terramj.control import mpc_problem as problem
from terramj.control.base import Controller
from terramj.control.gains import Gain
from terramj.vehicle.sensing import wheel_centre_velocity

__all__ = ["MPCFollower"]

NZ, NU = problem.NZ, problem.NU  # state and input sizes


class MPCFollower(Controller):
    """K10: LTV-MPC over (P, psi, v_x, r) with motor and traction constraints (module doc)."""

    #: At budget 144 on the mixed training set r_rate sat at the bottom of 0.05-5 (0.0506,
    #: tuning/budget144/mpc.at_bound.json): it reaches 0.005, two decades below the default.
    GAINS = (
        Gain("q_position", 2.0, 200.0, log=True),
        Gain("q_heading", 0.05, 5.0, log=True),
        Gain("r_torque", 0.005, 0.5, log=True),
        Gain("r_rate", 0.005, 5.0, log=True),
    )

    def __init__(
        self,
        horizon=15,
        step=0.1,
        q_position=20.0,
        q_heading=0.5,
        q_speed=1.0,
        r_torque=0.05,
        r_rate=0.5,
        disturbance_filter=0.2,
        max_iterations=4000,
        **outer,
    ):
        super().__init__(**outer)
        if int(horizon) < 2 or not step > 0:
            raise ValueError(f"horizon must be >= 2 and step > 0, got {horizon!r}, {step!r}")
        self.horizon, self.step = int(horizon), float(step)
        self.q_position, self.q_heading, self.q_speed = (
            float(q_position),
            float(q_heading),
            float(q_speed),
        )
        self.r_torque, self.r_rate = float(r_torque), float(r_rate)
        self.disturbance_filter = float(disturbance_filter)
        self.max_iterations = int(max_iterations)
        self._build()

    # --- the QP's fixed structure --------------------------------------------------------
    def _build(self) -> None:
        N, h = self.horizon, self.step
        nx = N * NZ + N * NU
        self._nx = nx
        zi = lambda k, j: (k - 1) * NZ + j  # noqa: E731  state j of z_k, k = 1..N
        ui = lambda k, j: N * NZ + k * NU + j  # noqa: E731  input j of u_k, k = 0..N-1
        rows, cols, tags = [], [], []  # tags: how each entry's value is computed

        def entry(r, c, tag):
            rows.append(r)
            cols.append(c)
            tags.append(tag)

        # dynamics, rows 0 .. 5N-1: z_k+1 - (I + h A_k) z_k - h B u_k = c_k
        for k in range(N):
            for j in range(NZ):
                r = k * NZ + j
                entry(r, zi(k + 1, j), ("one",))
                if k > 0:
                    for c in range(NZ):
                        if (j, c) in _JACOBIAN_PATTERN or j == c:
                            entry(r, zi(k, c), ("A", k, j, c))
            entry(k * NZ + 3, ui(k, 0), ("const", -h * self.rover.b_speed))
            entry(k * NZ + 3, ui(k, 1), ("const", -h * self.rover.b_speed))
            entry(k * NZ + 4, ui(k, 0), ("const", h * self.rover.b_yaw))
            entry(k * NZ + 4, ui(k, 1), ("const", -h * self.rover.b_yaw))
        base = N * NZ
        # per step k, 5 rows: motor line left/right, differential, traction left/right
        for k in range(N):
            r0 = base + 5 * k
            for i in range(2):
                entry(r0 + i, ui(k, i), ("one",))
                if k > 0:  # + k_e eta (v -+ e r) / (R (1 - s_i))
                    entry(r0 + i, zi(k, 3), ("emf_v", i))
                    entry(r0 + i, zi(k, 4), ("emf_r", i))
            entry(r0 + 2, ui(k, 0), ("const", -1.0))
            entry(r0 + 2, ui(k, 1), ("const", 1.0))
            entry(r0 + 3, ui(k, 0), ("dir", 0))
            entry(r0 + 4, ui(k, 1), ("dir", 1))
        n_rows = base + 5 * N
        # the CSC data order of the entries (one structure; values change every step)
        order = sp.csc_matrix(
            (np.arange(1, len(rows) + 1, dtype=np.float64), (rows, cols)), shape=(n_rows, nx)
        )
        self._perm = order.data.astype(np.int64) - 1
        self._rows_cols = (np.array(rows), np.array(cols))
        # how each entry's value is computed, as index arrays (one vector operation each)
        self._fixed = np.array([t[1] if t[0] == "const" else 1.0 for t in tags])
        self._a_entries = np.array([n for n, t in enumerate(tags) if t[0] == "A"], dtype=np.int64)
        self._a_index = np.array([t[1:] for t in tags if t[0] == "A"], dtype=np.int64).reshape(
            -1, 3
        )
        e = self.rover.half_track
        emf = [
            (n, t[1], 1.0 if t[0] == "emf_v" else (-e if t[1] == 0 else e))
            for n, t in enumerate(tags)
            if t[0] in ("emf_v", "emf_r")
        ]
        self._emf_entries = np.array([x[0] for x in emf], dtype=np.int64)
        self._emf_wheel = np.array([x[1] for x in emf], dtype=np.int64)
        self._emf_factor = np.array([x[2] for x in emf])
        direction = [(n, t[1]) for n, t in enumerate(tags) if t[0] == "dir"]
        self._dir_entries = np.array([x[0] for x in direction], dtype=np.int64)
        self._dir_wheel = np.array([x[1] for x in direction], dtype=np.int64)
        self._n_rows = n_rows
        self._lo, self._hi = _bound_template(N, self.rover.motor_stall_torque)
        Ts = self.rover.motor_stall_torque
        # fixed cost: diagonal state weights, input weight and the tridiagonal rate weight
        w_state = np.tile([self.q_position, self.q_position, self.q_heading, self.q_speed, 0.0], N)
        Pz = sp.diags(w_state)
        du = sp.diags([1.0], [0], shape=(N, N)) - sp.diags([1.0], [-1], shape=(N, N))
        R_rate = (du.T @ du) * (self.r_rate / Ts**2)
        Pu = sp.kron(R_rate + sp.eye(N) * (self.r_torque / Ts**2), sp.eye(NU))
        self._P = sp.triu(sp.block_diag([Pz, Pu]), format="csc") * 2.0
        self._w_state = w_state
        self._solver = None

    def reset_inner(self) -> None:
        self._solver = None
        self._previous = None  # (t, predicted states z_0..z_N) of the last solution
        self._last_u = np.zeros(NU)
        self._last_m = None
        self.disturbance = np.zeros(2)  # (f_v, f_r), m/s^2 and rad/s^2
        self.solve_times = []
        self.failures = 0  # QPs without a usable solution (the fallback input was applied)
        self.unsolved = 0  # QPs whose solver stopped short of its tolerance
        self.iterations = []
        self.plan = None  # (predicted states z_0..z_N, inputs u_0..u_N-1) of the last QP
        self._torque = np.zeros(NU)

    # --- model ---------------------------------------------------------------------------
    def _drift_and_jacobian(self, zbar):
        """f(z) of the module doc without the inputs and the disturbance, and d f / d z
        (entries outside ``_JACOBIAN_PATTERN`` 0), per row of z (compiled:
        ``mpc_problem.drift_and_jacobian``)."""
        rover = self.rover
        D = rover.rear_axle + rover.tracking_offset
        k = rover.mass * rover.rear_axle * rover.wheel_radius**2
        return problem.drift_and_jacobian(zbar, D, k, rover.d1, rover.d2)

    def _update_disturbance(self, m) -> None:
        rover = self.rover
        if self._last_m is not None:
            prev = self._last_m
            torque = 0.5 * (prev.motor_torque + m.motor_torque)  # over the last period
            a_v, a_r = rover.drift(prev.velocity[0], prev.yaw_rate)
            raw = np.array(
                [
                    (m.velocity[0] - prev.velocity[0]) / self.dt
                    - a_v
                    - rover.b_speed * (torque[0] + torque[1]),
                    (m.yaw_rate - prev.yaw_rate) / self.dt
                    - a_r
                    - rover.b_yaw * (torque[1] - torque[0]),
                ]
            )
            alpha = self.dt / (self.disturbance_filter + self.dt)
            self.disturbance += alpha * (raw - self.disturbance)
        self._last_m = m

    # --- the controller ------------------------------------------------------------------
    def desired_speed_and_yaw_rate(self, m):
        """Solves the QP; returns its predicted (v_x, r) one horizon step ahead (for logs)
        and keeps the first input for ``inner``."""
        tic = time.perf_counter()
        self._update_disturbance(m)
        z_pred = self._solve(m)
        self.solve_times.append(time.perf_counter() - tic)
        return z_pred[1, 3:5].copy()

    def inner(self, m, desired, desired_rate):
        return self._torque.copy()

    def _solve(self, m) -> np.ndarray:
        """One QP (module doc) at measurement ``m``: the torque to apply, and the predicted
        states over the horizon (world positions) returned."""
        rover, N, h = self.rover, self.horizon, self.step
        z0 = np.array(
            [*m.tracking_point(rover.tracking_offset), m.heading, *m.velocity[:1], m.yaw_rate]
        )
        # positions relative to the tracking point now: the QP's rows stay O(1 m), so that
        # OSQP's relative tolerance is one on the torques too
        origin = z0[:2].copy()
        z0[:2] = 0.0
        times = m.t + h * np.arange(N + 2)
        targets = self._targets(m, origin, times)
        zbar = self._linearization_points(m, z0, origin, times)
        f, J = self._drift_and_jacobian(zbar)
        fhat = np.array([0.0, 0.0, 0.0, *self.disturbance])
        # c_k = h (f(z_bar_k) - A_k z_bar_k + f_hat); with z_bar_0 = z_0 the first block is
        # z_1 = z_0 + h (f(z_0) + B u_0 + f_hat)
        offset = h * (f - np.einsum("kjc,kc->kj", J, zbar) + fhat)
        offset[0] = z0 + h * (f[0] + fhat)
        cap, direction = self.traction_cap(m)  # K1 now, held over the horizon
        values, lo, hi = self._constraints(m, J, offset, cap, direction)
        q = np.zeros(self._nx)
        q[: N * NZ] = -2.0 * self._w_state * targets.ravel()
        q[N * NZ : N * NZ + NU] = -2.0 * (self.r_rate / rover.motor_stall_torque**2) * self._last_u
        result = self._qp(values, q, lo, hi)
        self.iterations.append(int(result.info.iter))
        self.unsolved += int(result.info.status != "solved")
        x = result.x
        if x is None or not np.all(np.isfinite(x)):
            self.failures += 1
            self._torque = self._fallback(m, cap)
            z_pred = np.vstack([z0, zbar[1:], zbar[-1:]])
            z_pred[:, :2] += origin
            self._previous = None
        else:
            u = x[N * NZ :].reshape(N, NU)
            self._torque = u[0].copy()
            z_pred = np.vstack([z0, x[: N * NZ].reshape(N, NZ)])
            z_pred[:, :2] += origin  # back in the world
            self._previous = (m.t, z_pred)
            self.plan = (z_pred, u.copy())
        self._last_u = self._torque.copy()
        return z_pred

    def _targets(self, m, origin, times) -> np.ndarray:
        """(N, NZ) state targets at the horizon's times: the reference's positions (relative
        to ``origin``), its heading (unwrapped about the rover's) and its speed (compiled:
        ``mpc_problem.targets``)."""
        p_ref = np.asarray(self.reference.position(times)) - origin
        return problem.targets(p_ref, float(m.heading), self.step, self.horizon)

    def _linearization_points(self, m, z0, origin, times) -> np.ndarray:
        """z_bar_0 .. z_bar_N-1: the last prediction at this horizon's times, or the state
        held (compiled: ``mpc_problem.linearization_points``)."""
        N, h = self.horizon, self.step
        if self._previous is None:
            return np.repeat(z0[None, :], N, axis=0)
        t_prev, z_prev = self._previous
        return problem.linearization_points(
            z0, origin, times, float(m.heading), float(t_prev), z_prev, N, h
        )

    def _constraints(self, m, J, offset, cap, direction):
        """The constraint matrix's values (in the entries' order) and the rows' bounds: the
        dynamics (equalities), the motor line at the predicted back EMF, the differential's
        stall torque and K1's traction cap (compiled: ``mpc_problem``)."""
        rover, N, h = self.rover, self.horizon, self.step
        Ts = rover.motor_stall_torque
        omega0 = np.ascontiguousarray(m.wheel_speed[:2], dtype=np.float64)
        v_wheel = np.ascontiguousarray(wheel_centre_velocity(m, rover)[0, :2])
        kemf = rover.motor_back_emf * rover.gear_ratio
        emf_gain = problem.slip_gain(omega0, v_wheel, rover.wheel_radius, kemf)
        values = problem.constraint_values(
            J,
            h,
            self._fixed,
            self._a_entries,
            self._a_index,
            self._emf_entries,
            self._emf_wheel,
            self._emf_factor,
            self._dir_entries,
            self._dir_wheel,
            emf_gain,
            np.asarray(direction, dtype=np.float64),
        )
        differential = Ts * (1.0 + self.pivot_share(m))  # K12
        cap = np.asarray(cap, dtype=np.float64)
        lo, hi = problem.bounds(self._lo, self._hi, offset, N, Ts, kemf, omega0, differential, cap)
        return values, lo, hi

    def _qp(self, values, q, lo, hi):
        """OSQP's result for this step: set up at the first step, then updated (warm)."""
        if self._solver is None:
            rows, cols = self._rows_cols
            A = sp.csc_matrix((values, (rows, cols)), shape=(self._n_rows, self._nx))
            self._solver = osqp.OSQP()
            self._solver.setup(
                self._P,
                q,
                A,
                lo,
                hi,
                verbose=False,
                warm_starting=True,
                polishing=True,
                eps_abs=1e-4,
                eps_rel=1e-5,
                max_iter=self.max_iterations,
            )
        else:
            self._solver.update(q=q, l=lo, u=hi, Ax=values[self._perm])
        return self._solver.solve(raise_error=False)

    def _fallback(self, m, cap) -> np.ndarray:
        """The last command within this step's limits (a QP without a solution)."""
        lo, hi = self.rover.motor_torque_range(m.wheel_speed[:2])
        return np.clip(self._last_u, lo, np.minimum(hi, cap))

    def diagnostics(self):
        last = self.solve_times[-1] if self.solve_times else 0.0
        return {
            "solve_ms": 1e3 * last,
            "f_v": float(self.disturbance[0]),
            "f_r": float(self.disturbance[1]),
        }


def _bound_template(N: int, Ts: float) -> tuple[np.ndarray, np.ndarray]:
    """The rows' bounds that never change (the dynamics' rows are written every step): per
    step the motor lines +-Ts (the first step's are moved by the measured spin), the
    tractions' lower bound -inf."""
    base, n_rows = N * NZ, N * NZ + 5 * N
    lo, hi = np.zeros(n_rows), np.zeros(n_rows)
    for k in range(N):
        r0 = base + 5 * k
        lo[r0 : r0 + 2], hi[r0 : r0 + 2] = -Ts, Ts
        lo[r0 + 3 : r0 + 5] = -np.inf
    return lo, hi


#: The entries of d f / d z that can be nonzero (row, column), beside the identity.
_JACOBIAN_PATTERN = frozenset(
    [(0, 2), (0, 3), (0, 4), (1, 2), (1, 3), (1, 4), (2, 4), (3, 4), (4, 3), (4, 4)]
)
