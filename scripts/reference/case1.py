#!/usr/bin/env python3
"""The paper's Case 1, written as a research script would write it: numpy, one Python loop
over the steps, one over the vehicles.

What it flies (the `paper` profile of `bridge simulate --scenario paper --case 1 --profile
paper`, saturation off as that run has it):

* four USVs, the leader on eta_r = 5 [cos 0.1t, sin 0.1t], the followers on the measured
  leader plus their offsets (eq 17), each with the fixed-time position and velocity loops
  (eqs 19-26), the tracking-error disturbance observers (eqs 27-28) and the yaw loop;
* the UAV above the boats' centre at 5 m (eq 30) under the prescribed-performance law:
  the funnel and the evolution path (eqs 32-34), the log transform (eqs 35-40), the
  command filter (eqs 41-44), the force (eq 45) and the adaptive rhohat, chat, dhat
  (eqs 48-50);
* the plant: the boats' 3-DOF dynamics with the current V_c and the force delta(t), the
  UAV's point mass with rho = 0.9, c = 0.05 and the wind, integrated by RK4 at dt = 5 ms
  for 30 s, the commands held over each step (zero-order hold), the controller sampled
  once per step.

Every value is the Rust code's (controller/src/config.rs `FormationConfig::paper`,
sitl-plant/src/scenario.rs, usv.rs, uav.rs, environment.rs), and so is the order of the
arithmetic where rounding could differ (the powers sig^a by square roots, as
`controller::sig::pow_abs` computes them): the two compute the same thing, and their
metrics agree to rounding (`--compare metrics.json` prints the differences).

    python scripts/reference/case1.py                       # the headline metrics
    python scripts/reference/case1.py --json out.json       # every metric, as metrics.json
    python scripts/reference/case1.py --compare DIR/metrics.json
"""

import argparse
import json
import math
import sys
import time

import numpy as np

# ---- the scenario (sitl-plant/src/scenario.rs, environment.rs) ----
DT = 0.005
DURATION = 30.0
USV_STARTS = [[0.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 2.0, 0.0], [2.0, 2.0, 0.0]]
LEADER_SURGE = 0.5
CURRENT = np.array([0.1, -0.05])
WIND = np.array([0.05, -0.05, -0.05])
UAV_START_P = [2.0, 2.0, 5.0]
UAV_START_V = [0.0, 0.0, -0.5]
UAV_DRAG = np.array([0.1, 0.1, 0.1])
UAV_RHO = np.array([0.9, 0.9, 0.9])  # efficiency, from t = 0
UAV_BIAS = np.array([0.05, 0.05, 0.05])  # N, from t = 0

# ---- the controller (controller/src/config.rs, FormationConfig::paper) ----
M = np.array([20.0, 15.0, 5.0])  # USV M = diag(m11, m22, m33), plant and model
D = np.array([2.0, 1.5, 0.8])  # USV D = diag(d11, d22, d33)
K_P1, K_P2, K_V1, K_V2 = 2.0, 1.5, 3.0, 2.0
G_P1, G_P2, G_V1, G_V2 = 1.0, 1.0, 1.5, 1.5
MU = 0.5
SIG_EPS = 1e-3
A1, A2 = 1.0 + MU, 1.0 - MU  # alpha of eq 16
B1, B2 = 1.0 + 0.5 * MU, 1.0 - 0.5 * MU  # beta of eqs 27-28
OFFSETS = [np.array(o) for o in ([0.0, 0.0], [1.5, 0.0], [-1.5, 0.0], [0.0, 1.0])]
RADIUS, OMEGA = 5.0, 0.1
ALTITUDE = 5.0

UAV_M, G = 1.0, 9.8
K1 = np.array([4.0, 4.0, 2.5])
K2 = np.array([8.0, 8.0, 4.0])
TAU_F = 0.1
G_RHO, G_C, G_D = 0.05, 0.5, 1.0
S_RHO, S_C, S_D = 0.001, 0.01, 0.01
RHO_MIN, RHO_MAX = 0.2, 2.0
RHO_0 = 0.0  # the paper profile's sigma-modification target
P_INF = np.array([0.05, 0.05, 0.1])
P0_SCALE, P0_MIN = 1.5, 0.5
T_F, T_C, N_PATH, DELTA = 3.0, 3.0, 2, 1.0
XI_LIM = DELTA * (1.0 - 1e-6)


def pow_abs(b, a):
    """b^a for b >= 0; the exponents of mu = 0.5 by square roots, as the Rust does."""
    if a == 1.5:
        return b * np.sqrt(b)
    if a == 0.5:
        return np.sqrt(b)
    if a == 1.25:
        return b * np.sqrt(np.sqrt(b))
    if a == 0.75:
        return np.sqrt(b) * np.sqrt(np.sqrt(b))
    if a == -0.25:
        return 1.0 / np.sqrt(np.sqrt(b))
    return b**a


def sig(x, a):
    """sig^a(x) = |x|^a sgn(x) (eq 15)."""
    return np.copysign(pow_abs(np.abs(x), a), x)


def sig_dot(x, dx, a):
    """d/dt sig^a(x); for a < 1 regularised: a (x^2 + eps^2)^((a-1)/2) dx."""
    if a >= 1.0:
        return a * pow_abs(np.abs(x), a - 1.0) * dx
    return a * pow_abs(x * x + SIG_EPS * SIG_EPS, 0.5 * (a - 1.0)) * dx


def wrap_angle(a):
    if -math.pi < a <= math.pi:
        return a
    w = (a + math.pi) % (2.0 * math.pi) - math.pi
    return w + 2.0 * math.pi if w <= -math.pi else w


def environment(t):
    """V_c, delta(t) (body N, N, N m) and the wind at t. The cosine is a sine of phase pi/2,
    as the plant evaluates it."""
    delta = np.array(
        [
            0.6 + 0.1 * math.sin(0.3 * t),
            -0.4 + 0.1 * math.sin(0.3 * t + math.pi / 2),
            0.1 * math.sin(0.2 * t),
        ]
    )
    return CURRENT, delta, WIND


def usv_derivative(x, tau, env):
    """d[x, y, psi, u, v, r]/dt: eq 4 with the current, eq 6."""
    current, delta, _ = env
    s, c = math.sin(x[2]), math.cos(x[2])
    u, v, r = x[3], x[4], x[5]
    nu = x[3:6]
    cor = np.array([-M[1] * v * r, M[0] * u * r, (M[1] - M[0]) * u * v])
    nu_dot = (tau + delta - cor - D * nu) / M
    return np.array([c * u - s * v + current[0], s * u + c * v + current[1], r, *nu_dot])


def uav_derivative(x, force, env):
    """d[p, v]/dt: eq 10, m dv/dt = rho F + c + d_w - n v - m g e3 (altitude up)."""
    wind = env[2]
    v = x[3:6]
    f = UAV_RHO * force + UAV_BIAS + wind - UAV_DRAG * v - np.array([0.0, 0.0, UAV_M * G])
    return np.concatenate((v, f / UAV_M))


def rk4(f, x, u, env_t, env_h, env_dt):
    h2 = 0.5 * DT
    k1 = f(x, u, env_t)
    k2 = f(x + k1 * h2, u, env_h)
    k3 = f(x + k2 * h2, u, env_h)
    k4 = f(x + k3 * DT, u, env_dt)
    return x + (k1 + (k2 + k3) * 2.0 + k4) * (DT / 6.0)


def usv_measurement(x, tau, env):
    """eta, nu, the velocity over ground and its acceleration from the dynamics."""
    d = usv_derivative(x, tau, env)
    s, c = math.sin(x[2]), math.cos(x[2])
    u, v, r = x[3], x[4], x[5]
    vel = np.array([c * u - s * v, s * u + c * v]) + env[0]
    acc = np.array([(-s * u - c * v) * r + (c * d[3] - s * d[4]), (c * u - s * v) * r + (s * d[3] + c * d[4])])
    return x[0:3], x[3:6], vel, acc


def reference(t):
    """eta_r = 5 [cos 0.1t, sin 0.1t] and its derivatives."""
    s, c = math.sin(OMEGA * t), math.cos(OMEGA * t)
    w2 = OMEGA * OMEGA
    p = RADIUS * np.array([c, s])
    v = RADIUS * OMEGA * np.array([-s, c])
    a = -RADIUS * w2 * np.array([c, s])
    j = RADIUS * w2 * OMEGA * np.array([s, -c])
    return p, v, a, j


def heading(v, a, j):
    """psi_d of the reference velocity and its two derivatives."""
    v2 = v[0] * v[0] + v[1] * v[1]
    cross = v[0] * a[1] - v[1] * a[0]
    dcross = v[0] * j[1] - v[1] * j[0]
    dv2 = 2.0 * (v[0] * a[0] + v[1] * a[1])
    return math.atan2(v[1], v[0]), cross / v2, (dcross * v2 - cross * dv2) / (v2 * v2)


class Usv:
    """One boat's law: position loop (eqs 19-23), velocity loop (eqs 24-26), yaw loop,
    the tracking-error observers (eqs 27-28)."""

    def __init__(self):
        self.dhat_p = np.zeros(2)
        self.dhat_v = np.zeros(2)
        self.dhat_r = 0.0

    def step(self, eta, nu, vel, p_d, v_d_pt, a_d_pt, hdg):
        psi, r = eta[2], nu[2]
        s, c = math.sin(psi), math.cos(psi)
        nu2 = nu[0:2]
        # Position loop.
        e_p = eta[0:2] - p_d
        de_p = vel - v_d_pt
        rate_p = sig(e_p, B1) * G_P1 + sig(e_p, B2) * G_P2
        u_p = sig(e_p, A1) * K_P1 + sig(e_p, A2) * K_P2 + self.dhat_p
        du_p = sig_dot(e_p, de_p, A1) * K_P1 + sig_dot(e_p, de_p, A2) * K_P2 + rate_p
        w = v_d_pt - u_p
        v_d = np.array([c * w[0] + s * w[1], -s * w[0] + c * w[1]])  # R1(psi)^T w
        dw = a_d_pt - du_p
        dv_d = np.array([-s * w[0] + c * w[1], -c * w[0] - s * w[1]]) * r + np.array(
            [c * dw[0] + s * dw[1], -s * dw[0] + c * dw[1]]
        )
        # Velocity loop, eq 25 with the coupling term of eq 56.
        e_v = nu2 - v_d
        cor = np.array([-M[1] * nu[1] * r, M[0] * nu[0] * r, (M[1] - M[0]) * nu[0] * nu[1]])
        u_v = sig(e_v, A1) * K_V1 + sig(e_v, A2) * K_V2 + self.dhat_v
        rt_ep = np.array([c * e_p[0] + s * e_p[1], -s * e_p[0] + c * e_p[1]])
        tau_uv = M[0:2] * (dv_d - u_v) + cor[0:2] + D[0:2] * nu2 - rt_ep
        # Yaw loop.
        psi_d, dpsi_d, ddpsi_d = hdg
        e_psi = wrap_angle(psi - psi_d)
        de_psi = r - dpsi_d
        r_d = dpsi_d - K_P1 * sig(e_psi, A1) - K_P2 * sig(e_psi, A2)
        dr_d = ddpsi_d - K_P1 * sig_dot(e_psi, de_psi, A1) - K_P2 * sig_dot(e_psi, de_psi, A2)
        e_r = r - r_d
        tau_r = M[2] * (dr_d - K_V1 * sig(e_r, A1) - K_V2 * sig(e_r, A2) - self.dhat_r) + cor[2] + D[2] * r - e_psi
        # Observers (forward Euler).
        self.dhat_p = self.dhat_p + rate_p * DT
        self.dhat_v = self.dhat_v + (sig(e_v, B1) * G_V1 + sig(e_v, B2) * G_V2) * DT
        self.dhat_r = self.dhat_r + (sig(e_r, B1) * G_V1 + sig(e_r, B2) * G_V2) * DT
        return np.array([tau_uv[0], tau_uv[1], tau_r]), e_p


class Uav:
    """The prescribed-performance law of Case 1 (eqs 30-50), paper profile."""

    def __init__(self):
        self.t0 = None
        self.rho_hat = np.ones(3)
        self.c_hat = np.zeros(3)
        self.d_hat = np.zeros(3)
        self.alpha_f = None
        self.clips = 0

    def step(self, t, p, v, target_p, target_v):
        e = p - target_p
        if self.t0 is None:  # the funnel and the path start from the first error
            self.t0 = t
            self.e0 = e
            self.p0 = np.maximum(np.maximum(P0_SCALE * np.abs(e), P0_MIN), P_INF)
        tf = t - self.t0
        # Funnel (eqs 32-33) and evolution path (eq 34).
        if tf >= T_F:
            rho_p, drho_p = P_INF, np.zeros(3)
        else:
            rem = (T_F - max(tf, 0.0)) / T_F
            span = self.p0 - P_INF
            rho_p, drho_p = span * (rem * rem) + P_INF, span * (-2.0 * rem / T_F)
        if tf >= T_C:
            y, dy = np.zeros(3), np.zeros(3)
        else:
            q = 1.0 - max(tf, 0.0) / T_C
            y, dy = self.e0 * q**N_PATH, self.e0 * (-N_PATH / T_C * q ** (N_PATH - 1))
        # Transform (eqs 35-40), with the guard |xi| < delta.
        eps = e - y
        raw = eps / rho_p
        xi = np.clip(raw, -XI_LIM, XI_LIM)
        self.clips += int(np.count_nonzero(np.abs(raw) > XI_LIM))
        z = 0.5 * np.log((DELTA + xi) / (DELTA - xi))
        r = DELTA / (rho_p * (DELTA * DELTA - xi * xi))
        pi = eps * drho_p / rho_p
        # Virtual law (eq 41), command filter (eqs 42-43), s (eq 44), force (eq 45).
        alpha = -(K1 * z) / r + dy + pi + target_v
        if self.alpha_f is None:
            self.alpha_f = alpha
        d_alpha_f = (alpha - self.alpha_f) / TAU_F
        s = v - self.alpha_f
        bracket = (-(K2 * s) + d_alpha_f) * UAV_M - self.c_hat - self.d_hat - r * z + np.array([0.0, 0.0, UAV_M * G])
        force = bracket / self.rho_hat
        # The filter over the step (exact), the adaptive laws (eqs 48-50, Euler), rhohat projected.
        self.alpha_f = alpha + (self.alpha_f - alpha) * math.exp(-DT / TAU_F)
        d_rho = s * force * G_RHO - (self.rho_hat - RHO_0) * S_RHO
        d_c = s * G_C - self.c_hat * S_C
        d_d = s * G_D - self.d_hat * S_D
        self.rho_hat = np.clip(self.rho_hat + d_rho * DT, RHO_MIN, RHO_MAX)
        self.c_hat = self.c_hat + d_c * DT
        self.d_hat = self.d_hat + d_d * DT
        return force, e, eps, rho_p


class Metrics:
    """The figures of controller/src/metrics.rs, accumulated per step."""

    def __init__(self):
        self.samples = 0
        self.steady_from = DURATION * 2.0 / 3.0 - 1e-9 * DURATION
        self.usv_settle = [None, None, None]
        self.ss_sum, self.ss_n, self.ss_max = 0.0, 0, None
        self.dropped_at, self.prev_worst, self.rebound = None, math.nan, 0.0
        self.usv_peak, self.usv_max, self.usv_final = 0.0, 0.0, math.nan
        self.ratio_e, self.ratio_eps = np.zeros(3), np.zeros(3)
        self.e_out, self.eps_out = 0, 0
        self.uav_settle = [None, None, None]
        self.uav_ss_max = [None, None, None]
        self.min_alt = None
        self.prev_force = None
        self.tv = np.zeros(3)
        self.uav_peak = 0.0

    def push(self, t, e_ps, taus, uav_e, uav_eps, funnel, alt, force):
        self.samples += 1
        steady = t >= self.steady_from
        worst = max(math.sqrt(e[0] * e[0] + e[1] * e[1]) for e in e_ps)
        for k, thr in enumerate((0.05, 0.01, 0.001)):
            if worst >= thr:
                self.usv_settle[k] = None
            elif self.usv_settle[k] is None:
                self.usv_settle[k] = t
        if steady:
            self.ss_sum += worst
            self.ss_n += 1
            self.ss_max = worst if self.ss_max is None else max(self.ss_max, worst)
        if self.dropped_at is not None:
            if worst > self.prev_worst:
                self.rebound = max(self.rebound, worst)
        elif worst < 0.05:
            self.dropped_at = t
        self.prev_worst = worst
        self.usv_max = max(self.usv_max, worst)
        self.usv_final = worst
        for tau in taus:
            self.usv_peak = max(self.usv_peak, math.sqrt(tau[0] * tau[0] + tau[1] * tau[1]))
        ae, aeps = np.abs(uav_e), np.abs(uav_eps)
        self.ratio_e = np.maximum(self.ratio_e, ae / funnel)
        self.ratio_eps = np.maximum(self.ratio_eps, aeps / funnel)
        self.e_out += int(np.any(ae >= funnel))
        self.eps_out += int(np.any(aeps >= funnel))
        for k in range(3):
            if ae[k] >= P_INF[k]:
                self.uav_settle[k] = None
            elif self.uav_settle[k] is None:
                self.uav_settle[k] = t
            if steady:
                m = self.uav_ss_max[k]
                self.uav_ss_max[k] = float(ae[k]) if m is None else max(m, float(ae[k]))
        self.min_alt = alt if self.min_alt is None else min(self.min_alt, alt)
        if self.prev_force is not None and t >= 2.0 - 1e-9:
            self.tv += np.abs(force - self.prev_force)
        self.prev_force = force
        self.uav_peak = max(self.uav_peak, math.sqrt(force[0] ** 2 + force[1] ** 2 + force[2] ** 2))


def run():
    usv_x = [np.array([*s, LEADER_SURGE if i == 0 else 0.0, 0.0, 0.0]) for i, s in enumerate(USV_STARTS)]
    usv_tau = [np.zeros(3) for _ in usv_x]
    uav_x = np.array([*UAV_START_P, *UAV_START_V])
    uav_force = np.zeros(3)
    usvs = [Usv() for _ in usv_x]
    uav = Uav()
    metrics = Metrics()
    t = 0.0
    env_now = environment(t)
    for _ in range(int(round(DURATION / DT))):
        # Measure (every boat with its held force).
        meas = [usv_measurement(x, tau, env_now) for x, tau in zip(usv_x, usv_tau)]
        # Control: the leader on the reference, the followers on the measured leader (eq 17).
        r_p, r_v, r_a, r_j = reference(t)
        hdg = heading(r_v, r_a, r_j)
        l_eta, _, l_vel, l_acc = meas[0]
        e_ps = []
        for i, (eta, nu, vel, _) in enumerate(meas):
            if i == 0:
                p_d, v_d, a_d = r_p + OFFSETS[0], r_v, r_a
            else:
                p_d, v_d, a_d = l_eta[0:2] + OFFSETS[i], l_vel, l_acc
            usv_tau[i], e_p = usvs[i].step(eta, nu, vel, p_d, v_d, a_d, hdg)
            e_ps.append(e_p)
        # The UAV above the centre of the four boats at H_d (eq 30).
        p_c = sum(m[0][0:2] for m in meas) / len(meas)
        v_c = sum(m[2] for m in meas) / len(meas)
        target_p = np.array([p_c[0], p_c[1], ALTITUDE])
        target_v = np.array([v_c[0], v_c[1], 0.0])
        uav_force, e, eps, funnel = uav.step(t, uav_x[0:3], uav_x[3:6], target_p, target_v)
        metrics.push(t, e_ps, usv_tau, e, eps, funnel, uav_x[2], uav_force)
        # The plant over dt, the commands held (RK4, the environment at the stage times).
        env_half, env_next = environment(t + 0.5 * DT), environment(t + DT)
        for i in range(len(usv_x)):
            usv_x[i] = rk4(usv_derivative, usv_x[i], usv_tau[i], env_now, env_half, env_next)
        uav_x = rk4(uav_derivative, uav_x, uav_force, env_now, env_half, env_next)
        t = t + DT
        env_now = env_next
    return metrics, uav


def as_metrics_json(mt, uav):
    """The figures in metrics.json's layout (the fields this script computes)."""
    fl = lambda v: [float(x) for x in v]  # noqa: E731
    return {
        "scenario": "paper",
        "case": 1,
        "profile": "paper",
        "saturation": False,
        "dt": DT,
        "duration": DURATION,
        "samples": mt.samples,
        "usv": {
            "settle_time_s": dict(zip(("0.05", "0.01", "0.001"), mt.usv_settle)),
            "steady_state_mean_m": mt.ss_sum / mt.ss_n,
            "steady_state_max_m": mt.ss_max,
            "rebound_m": mt.rebound,
            "rebound_from_s": mt.dropped_at,
            "peak_force_n": mt.usv_peak,
            "max_error_m": mt.usv_max,
            "final_error_m": mt.usv_final,
        },
        "uav": {
            "max_ratio_e": fl(mt.ratio_e),
            "max_ratio_eps": fl(mt.ratio_eps),
            "funnel_violations": uav.clips,
            "samples_e_outside": mt.e_out,
            "samples_eps_outside": mt.eps_out,
            "settle_time_s": mt.uav_settle,
            "steady_state_max_m": mt.uav_ss_max,
            "min_altitude_m": float(mt.min_alt),
            "final": {
                "rho_hat": fl(uav.rho_hat),
                "c_hat": fl(uav.c_hat),
                "d_hat": fl(uav.d_hat),
                "c_plus_d_hat": fl(uav.c_hat + uav.d_hat),
            },
            "force_total_variation_n": fl(mt.tv),
            "peak_force_n": mt.uav_peak,
        },
    }


HEADLINE = [
    ("usv.final_error_m", "USV worst final error (m)"),
    ("usv.steady_state_max_m", "USV steady-state max (m)"),
    ("usv.settle_time_s.0.05", "USV settle to 0.05 m (s)"),
    ("usv.peak_force_n", "USV peak force (N)"),
    ("uav.steady_state_max_m", "UAV steady-state max |e| per axis (m)"),
    ("uav.max_ratio_e", "UAV max |e|/p per axis"),
    ("uav.final.rho_hat", "UAV rhohat at 30 s"),
    ("uav.final.c_plus_d_hat", "UAV chat + dhat at 30 s (N)"),
    ("uav.force_total_variation_n", "UAV force total variation from 2 s (N)"),
    ("uav.funnel_violations", "UAV funnel guard clips"),
]


def lookup(d, dotted):
    for part in dotted.replace("0.05", "0_05").split("."):
        d = d[part.replace("0_05", "0.05")]
    return d


def leaves(a, b, path=""):
    """(path, python value, rust value) of every number both have."""
    if isinstance(a, dict):
        for k in a:
            if isinstance(b, dict) and k in b:
                yield from leaves(a[k], b[k], f"{path}.{k}" if path else k)
    elif isinstance(a, list):
        for i, (x, y) in enumerate(zip(a, b)):
            yield from leaves(x, y, f"{path}[{i}]")
    elif isinstance(a, (int, float)) and not isinstance(a, bool):
        yield path, a, b


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", metavar="PATH", help="write every metric, in metrics.json's layout")
    ap.add_argument("--compare", metavar="METRICS_JSON", help="print the differences with a Rust run's metrics.json")
    ap.add_argument("--quiet", action="store_true", help="print nothing (for timing)")
    args = ap.parse_args()
    t0 = time.perf_counter()
    mt, uav = run()
    wall = time.perf_counter() - t0
    out = as_metrics_json(mt, uav)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=2)
    if not args.quiet:
        print(f"Case 1, paper profile, saturation off: {mt.samples} steps in {wall:.2f} s")
        for key, label in HEADLINE:
            print(f"  {label}: {lookup(out, key)}")
    if args.compare:
        with open(args.compare) as f:
            rust = json.load(f)
        worst_abs, worst_rel = 0.0, 0.0
        print(f"against {args.compare} (python, rust, |difference|):")
        for path, py, rs in leaves(out, rust):
            if rs is None or py is None:
                same = rs is py
                print(f"  {path}: {py} {rs}{'' if same else '  DIFFERENT'}")
                continue
            diff = abs(py - rs)
            rel = diff / abs(rs) if rs != 0 else (0.0 if diff == 0 else math.inf)
            worst_abs, worst_rel = max(worst_abs, diff), max(worst_rel, rel)
            print(f"  {path}: {py!r} {rs!r} {diff:.3g}")
        print(f"largest difference: {worst_abs:.3g} absolute, {worst_rel:.3g} relative")
    return 0


if __name__ == "__main__":
    sys.exit(main())
