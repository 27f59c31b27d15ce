"""SciPy solve_ivp on the sheet's equations of P1 and H1, written by hand
(a transcription of tests/reference/{valve,pendulum,hydraulic}.rs), against
the tight reference bench/data/ref_{p1,h1}.csv (RK4, h = 1e-6).

Same protocol as benches/sim.rs: restart at the input step, samples every
1 ms, error = largest deviation relative to each state's range,
atol_i = rtol * range_i. Prints a table and RESULT lines.
"""
import math
import os
import sys
import time

import numpy as np
import scipy
from scipy.integrate import solve_ivp

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))

# ---- the sheet's parameters (tests/reference/params.rs) ----
p_s, p_t, beta, rho, C_d, w = 21e6, 0.0, 1.4e9, 850.0, 0.61, 0.02
xv_max, tau_v, p_tr = 0.5e-3, 0.002, 1e5
A_T, V_T10, V_T20, m_T, b_T, F_c, v_s = 2.0e-3, 1.2e-4, 1.2e-4, 5.0, 1500.0, 150.0, 1e-3
A_L, V_L10, V_L20, m_L, b_L, F_cL = 1.0e-3, 8e-5, 8e-5, 3.0, 500.0, 100.0
K_p, K_vff, K_F = 0.12, -5.2e-4, 1e-7
x_ref_step, t_step_H = 0.01, 0.01
F_ref_mean, F_ref_amp, F_ref_freq = 2000.0, 1500.0, 20.0
J_C, m_N, l_C, l_HC, k, c, g, K_phi = 40.0, 120.0, 0.3, 0.5, 1.15e5, 2000.0, 9.81, 0.06
phi_ref_step, t_step_P = 3.0 * math.pi / 180.0, 0.02

SQ = math.sqrt(2.0 / rho)
PTR2 = p_tr * p_tr


def orifice(dp, area):
    return C_d * area * SQ * dp / math.sqrt(math.sqrt(dp * dp + PTR2))


def valve_flows(xv, pa, pb):
    xp = max(xv, 0.0)
    xm = max(-xv, 0.0)
    qa = orifice(p_s - pa, w * xp) - orifice(pa - p_t, w * xm)
    qb = orifice(pb - p_t, w * xp) - orifice(p_s - pb, w * xm)
    return qa, qb


def spool_rate(u, xv):
    return (min(max(u, -xv_max), xv_max) - xv) / tau_v


def p1_rhs(t, y, on):
    phi, omega, p1, p2, xv = y
    s, co = math.sin(phi), math.cos(phi)
    v = l_HC * co * omega
    f_rod = (p1 - p2) * A_T - b_T * v - F_c * math.tanh(v / v_s)
    m = J_C + m_N * l_C * l_C + m_T * l_HC * l_HC * co * co
    torque = (l_HC * co * f_rod - k * phi - c * omega - m_N * g * l_C * s
              + m_T * l_HC * l_HC * s * co * omega * omega)
    qa, qb = valve_flows(xv, p1, p2)
    u = K_phi * ((phi_ref_step if on else 0.0) - phi)
    return [omega, torque / m, beta / V_T10 * (qa - A_T * v),
            beta / V_T20 * (A_T * v - qb), spool_rate(u, xv)]


M_EQ, B_EQ, F_EQ = m_T + m_L, b_T + b_L, F_c + F_cL


def h1_rhs(t, y, on):
    x, v, p1, p2, pl1, pl2, xvt, xvl = y
    u_t = K_p * ((x_ref_step if on else 0.0) - x)
    f_l = (pl1 - pl2) * A_L
    u_l = K_vff * v + K_F * (F_ref_mean + F_ref_amp * math.sin(2.0 * math.pi * F_ref_freq * t) - f_l)
    qa, qb = valve_flows(xvt, p1, p2)
    ql1, ql2 = valve_flows(xvl, pl1, pl2)
    f_hyd = (p1 - p2) * A_T - f_l
    f_fric = B_EQ * v + F_EQ * math.tanh(v / v_s)
    return [v, (f_hyd - f_fric) / M_EQ,
            beta / V_T10 * (qa - A_T * v), beta / V_T20 * (A_T * v - qb),
            beta / V_L10 * (ql1 + A_L * v), beta / V_L20 * (-A_L * v - ql2),
            spool_rate(u_t, xvt), spool_rate(u_l, xvl)]


MODELS = {
    "P1": (p1_rhs, [0.0, 0.0, 0.5 * p_s, 0.5 * p_s, 0.0], t_step_P, "ref_p1.csv"),
    "H1": (h1_rhs, [0.0, 0.0, 0.5 * p_s, 0.5 * p_s, 0.5 * p_s, 0.5 * p_s, 0.0, 0.0], t_step_H,
           "ref_h1.csv"),
}


def solve(rhs, y0, t_disc, times, method, rtol, atol):
    """Two segments, restart at t_disc; states at `times`; (rows, nfev, nsteps)."""
    rows = [list(y0)]
    nfev = 0
    nsteps = 0
    y = np.array(y0, dtype=float)
    t_end = times[-1]
    for a, b, on in ((0.0, t_disc, False), (t_disc, t_end, True)):
        te = [t for t in times if a + 1e-12 < t < b - 1e-12] + [b]
        sol = solve_ivp(rhs, (a, b), y, method=method, t_eval=te, rtol=rtol, atol=atol,
                        args=(on,))
        if sol.status != 0:
            raise RuntimeError(sol.message)
        nfev += sol.nfev
        nsteps += len(sol.t)  # lower bound; solve_ivp does not report steps
        rows.extend(sol.y.T.tolist())
        y = sol.y[:, -1]
    return rows, nfev


def max_rel_error(ref, rows):
    ref = np.asarray(ref)
    rows = np.asarray(rows)
    rng = ref.max(axis=0) - ref.min(axis=0)
    rng[rng == 0] = 1.0
    return float((np.abs(rows - ref) / rng).max())


def main():
    quick = "--quick" in sys.argv
    # half decades, as benches/sim.rs sweeps
    rtols = [1e-4, 1e-6] if quick else [1e-4, 3e-5, 1e-5, 3e-6, 1e-6, 3e-7, 1e-7, 3e-8, 1e-8]
    methods = ["Radau", "BDF", "LSODA"]
    print(f"# SciPy {scipy.__version__}, NumPy {np.__version__}, Python {sys.version.split()[0]}")
    print(f"| model | rtol | method | time | max error (of range) | rhs evals |")
    print(f"|---|---|---|---|---|---|")
    results = []
    for name, (rhs, y0, t_disc, ref_file) in MODELS.items():
        data = np.loadtxt(os.path.join(ROOT, "bench", "data", ref_file), delimiter=",", skiprows=1)
        times = data[:, 0].tolist()
        ref = data[:, 1:]
        rng = ref.max(axis=0) - ref.min(axis=0)
        rng[rng == 0] = 1.0
        for rtol in rtols:
            atol = rtol * rng
            for method in methods:
                try:
                    rows, nfev = solve(rhs, y0, t_disc, times, method, rtol, atol)
                except Exception as e:  # a failed solve is reported, not fatal
                    print(f"| {name} | {rtol:.0e} | {method} | failed: {e} | | |")
                    continue
                err = max_rel_error(ref, rows)
                reps = 1 if quick else 5
                best = []
                for _ in range(reps):
                    t0 = time.perf_counter()
                    solve(rhs, y0, t_disc, times, method, rtol, atol)
                    best.append(time.perf_counter() - t0)
                secs = sorted(best)[len(best) // 2]
                print(f"| {name} | {rtol:.0e} | scipy {method} | {secs * 1e3:.1f} ms | {err:.1e} | {nfev} |",
                      flush=True)
                results.append(f"RESULT {name} scipy {method} {rtol:e} {secs:e} {err:e} 0 {nfev}")
    print()
    for r in results:
        print(r)


if __name__ == "__main__":
    main()
