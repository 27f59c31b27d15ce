/* SUNDIALS CVODE baseline (issue 7, item 3): the sheet's equations of P1 and
 * H1 written by hand in C (a transcription of tests/reference/{valve,pendulum,hydraulic}.rs), solved
 * by CVODE's BDF (variable order 1-5, Newton with the dense linear solver and
 * CVODE's difference-quotient Jacobian) at several tolerances, restarted at
 * the input step (CVodeReInit). Error against bench/data/ref_{p1,h1}.csv:
 * largest deviation over the 1 ms samples relative to each state's range;
 * atol_i = rtol * range_i (as benches/sim.rs and bench/scipy/bench.py).
 * Build and run: bash bench/cvode/run.sh */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <cvode/cvode.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

/* ---- the sheet's parameters (tests/reference/params.rs) ---- */
static const double p_s = 21e6, p_t = 0.0, beta = 1.4e9, rho = 850.0, C_d = 0.61, w = 0.02;
static const double xv_max = 0.5e-3, tau_v = 0.002, p_tr = 1e5;
static const double A_T = 2.0e-3, V_T10 = 1.2e-4, V_T20 = 1.2e-4, m_T = 5.0, b_T = 1500.0;
static const double F_c = 150.0, v_s = 1e-3;
static const double A_L = 1.0e-3, V_L10 = 8e-5, V_L20 = 8e-5, m_L = 3.0, b_L = 500.0, F_cL = 100.0;
static const double K_p = 0.12, K_vff = -5.2e-4, K_F = 1e-7, x_ref_step = 0.01, t_step_H = 0.01;
static const double F_ref_mean = 2000.0, F_ref_amp = 1500.0, F_ref_freq = 20.0;
static const double J_C = 40.0, m_N = 120.0, l_C = 0.3, l_HC = 0.5, k_j = 1.15e5, c_j = 2000.0;
static const double g = 9.81, K_phi = 0.06, t_step_P = 0.02;
#define PHI_REF_STEP (3.0 * M_PI / 180.0)

static inline double orifice(double dp, double area) {
    return C_d * area * sqrt(2.0 / rho) * dp / sqrt(sqrt(dp * dp + p_tr * p_tr));
}
static inline void valve_flows(double xv, double pa, double pb, double *qa, double *qb) {
    double xp = xv > 0.0 ? xv : 0.0, xm = -xv > 0.0 ? -xv : 0.0;
    *qa = orifice(p_s - pa, w * xp) - orifice(pa - p_t, w * xm);
    *qb = orifice(pb - p_t, w * xp) - orifice(p_s - pb, w * xm);
}
static inline double spool_rate(double u, double xv) {
    double s = u < -xv_max ? -xv_max : (u > xv_max ? xv_max : u);
    return (s - xv) / tau_v;
}

typedef struct { int on; long nrhs; } Data;

static int p1_rhs(double t, N_Vector yv, N_Vector dyv, void *ud) {
    (void)t;
    Data *d = ud;
    d->nrhs++;
    const double *y = N_VGetArrayPointer(yv);
    double *dy = N_VGetArrayPointer(dyv);
    double phi = y[0], omega = y[1], p1 = y[2], p2 = y[3], xv = y[4];
    double s = sin(phi), c = cos(phi);
    double v = l_HC * c * omega;
    double f_rod = (p1 - p2) * A_T - b_T * v - F_c * tanh(v / v_s);
    double m = J_C + m_N * l_C * l_C + m_T * l_HC * l_HC * c * c;
    double torque = l_HC * c * f_rod - k_j * phi - c_j * omega - m_N * g * l_C * s
                    + m_T * l_HC * l_HC * s * c * omega * omega;
    double qa, qb;
    valve_flows(xv, p1, p2, &qa, &qb);
    double u = K_phi * ((d->on ? PHI_REF_STEP : 0.0) - phi);
    dy[0] = omega;
    dy[1] = torque / m;
    dy[2] = beta / V_T10 * (qa - A_T * v);
    dy[3] = beta / V_T20 * (A_T * v - qb);
    dy[4] = spool_rate(u, xv);
    return 0;
}

static int h1_rhs(double t, N_Vector yv, N_Vector dyv, void *ud) {
    Data *d = ud;
    d->nrhs++;
    const double *y = N_VGetArrayPointer(yv);
    double *dy = N_VGetArrayPointer(dyv);
    double x = y[0], v = y[1], p1 = y[2], p2 = y[3], pl1 = y[4], pl2 = y[5], xvt = y[6], xvl = y[7];
    double u_t = K_p * ((d->on ? x_ref_step : 0.0) - x);
    double f_l = (pl1 - pl2) * A_L;
    double u_l = K_vff * v + K_F * (F_ref_mean + F_ref_amp * sin(2.0 * M_PI * F_ref_freq * t) - f_l);
    double qa, qb, ql1, ql2;
    valve_flows(xvt, p1, p2, &qa, &qb);
    valve_flows(xvl, pl1, pl2, &ql1, &ql2);
    double f_hyd = (p1 - p2) * A_T - f_l;
    double f_fric = (b_T + b_L) * v + (F_c + F_cL) * tanh(v / v_s);
    dy[0] = v;
    dy[1] = (f_hyd - f_fric) / (m_T + m_L);
    dy[2] = beta / V_T10 * (qa - A_T * v);
    dy[3] = beta / V_T20 * (A_T * v - qb);
    dy[4] = beta / V_L10 * (ql1 + A_L * v);
    dy[5] = beta / V_L20 * (-A_L * v - ql2);
    dy[6] = spool_rate(u_t, xvt);
    dy[7] = spool_rate(u_l, xvl);
    return 0;
}

typedef struct {
    const char *name;
    int n;
    CVRhsFn rhs;
    double y0[8];
    double t_disc;
    const char *ref;
} Case;

#define MAXROWS 1024
static double ref_t[MAXROWS], ref_y[MAXROWS][8], out_y[MAXROWS][8], range_y[8];
static int nrows;

static void load_ref(const char *path, int n) {
    FILE *f = fopen(path, "r");
    if (!f) { fprintf(stderr, "cannot open %s (run: cargo bench --bench sim -- --write-ref)\n", path); exit(1); }
    char line[4096];
    if (!fgets(line, sizeof line, f)) exit(1); /* header */
    nrows = 0;
    while (nrows < MAXROWS && fgets(line, sizeof line, f)) {
        char *p = line;
        ref_t[nrows] = strtod(p, &p);
        for (int j = 0; j < n; j++) { p++; ref_y[nrows][j] = strtod(p, &p); }
        nrows++;
    }
    fclose(f);
    for (int j = 0; j < n; j++) {
        double lo = INFINITY, hi = -INFINITY;
        for (int i = 0; i < nrows; i++) { lo = fmin(lo, ref_y[i][j]); hi = fmax(hi, ref_y[i][j]); }
        range_y[j] = hi > lo ? hi - lo : 1.0;
    }
}

/* One full solve; fills out_y; returns 0 on success. */
static int solve(const Case *c, double rtol, long *steps, long *nrhs) {
    SUNContext ctx;
    if (SUNContext_Create(NULL, &ctx)) return -1;
    int n = c->n;
    N_Vector y = N_VNew_Serial(n, ctx), atol = N_VNew_Serial(n, ctx);
    for (int j = 0; j < n; j++) { NV_Ith_S(y, j) = c->y0[j]; NV_Ith_S(atol, j) = rtol * range_y[j]; }
    Data d = {0, 0};
    void *mem = CVodeCreate(CV_BDF, ctx);
    CVodeInit(mem, c->rhs, 0.0, y);
    CVodeSVtolerances(mem, rtol, atol);
    CVodeSetUserData(mem, &d);
    CVodeSetMaxNumSteps(mem, 1000000);
    SUNMatrix A = SUNDenseMatrix(n, n, ctx);
    SUNLinearSolver LS = SUNLinSol_Dense(y, A, ctx);
    CVodeSetLinearSolver(mem, LS, A);
    CVodeSetStopTime(mem, c->t_disc);
    int rc = 0;
    for (int j = 0; j < n; j++) out_y[0][j] = c->y0[j];
    double t = 0.0;
    for (int i = 1; i < nrows && rc == 0; i++) {
        double tout = ref_t[i];
        if (!d.on && tout > c->t_disc + 1e-12) {
            /* finish the first segment exactly at the step, restart there */
            if (t < c->t_disc) {
                if (CVode(mem, c->t_disc, y, &t, CV_NORMAL) < 0) { rc = -1; break; }
            }
            d.on = 1;
            CVodeReInit(mem, c->t_disc, y);
            CVodeSetStopTime(mem, ref_t[nrows - 1]);
        }
        if (fabs(tout - c->t_disc) < 1e-12) tout = c->t_disc;
        if (CVode(mem, tout, y, &t, CV_NORMAL) < 0) { rc = -1; break; }
        for (int j = 0; j < n; j++) out_y[i][j] = NV_Ith_S(y, j);
    }
    long ns = 0, nf = 0, nfls = 0;
    CVodeGetNumSteps(mem, &ns);
    CVodeGetNumRhsEvals(mem, &nf);
    CVodeGetNumLinRhsEvals(mem, &nfls);
    *steps = ns;
    *nrhs = d.nrhs; /* all evaluations, difference-quotient Jacobians included */
    (void)nf; (void)nfls;
    CVodeFree(&mem);
    SUNLinSolFree(LS);
    SUNMatDestroy(A);
    N_VDestroy(y);
    N_VDestroy(atol);
    SUNContext_Free(&ctx);
    return rc;
}

static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

static int cmp(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

int main(int argc, char **argv) {
    int quick = argc > 1 && strcmp(argv[1], "--quick") == 0;
    const char *root = getenv("BGC_ROOT") ? getenv("BGC_ROOT") : ".";
    Case cases[2] = {
        {"P1", 5, p1_rhs, {0.0, 0.0, 0.5 * 21e6, 0.5 * 21e6, 0.0}, 0.02, "bench/data/ref_p1.csv"},
        {"H1", 8, h1_rhs, {0.0, 0.0, 0.5 * 21e6, 0.5 * 21e6, 0.5 * 21e6, 0.5 * 21e6, 0.0, 0.0}, 0.01,
         "bench/data/ref_h1.csv"},
    };
    (void)t_step_H; (void)t_step_P;
    /* half decades, as benches/sim.rs and bench/scipy/bench.py sweep */
    double rtols[9] = {1e-4, 3e-5, 1e-5, 3e-6, 1e-6, 3e-7, 1e-7, 3e-8, 1e-8};
    int nr = quick ? 2 : 9, reps = quick ? 3 : 21;
    printf("# SUNDIALS CVODE %s, BDF + dense LU, difference-quotient Jacobian\n", SUNDIALS_VERSION);
    printf("| model | rtol | method | time | max error (of range) | steps | rhs evals |\n|---|---|---|---|---|---|---|\n");
    char lines[32][256];
    int nl = 0;
    for (int k = 0; k < 2; k++) {
        const Case *c = &cases[k];
        char path[1024];
        snprintf(path, sizeof path, "%s/%s", root, c->ref);
        load_ref(path, c->n);
        for (int r = 0; r < nr; r++) {
            long steps, nrhs;
            if (solve(c, rtols[r], &steps, &nrhs)) { printf("| %s | %.0e | cvode bdf | failed | | | |\n", c->name, rtols[r]); continue; }
            double err = 0.0;
            for (int i = 0; i < nrows; i++)
                for (int j = 0; j < c->n; j++) err = fmax(err, fabs(out_y[i][j] - ref_y[i][j]) / range_y[j]);
            double ts[64];
            for (int q = 0; q < reps; q++) {
                long a, b;
                double t0 = now();
                solve(c, rtols[r], &a, &b);
                ts[q] = now() - t0;
            }
            qsort(ts, reps, sizeof(double), cmp);
            double secs = ts[reps / 2];
            printf("| %s | %.0e | cvode bdf | %.3f ms | %.1e | %ld | %ld |\n", c->name, rtols[r], secs * 1e3, err, steps, nrhs);
            snprintf(lines[nl++], 256, "RESULT %s cvode bdf %e %e %e %ld %ld", c->name, rtols[r], secs, err, steps, nrhs);
        }
    }
    printf("\n");
    for (int i = 0; i < nl; i++) printf("%s\n", lines[i]);
    return 0;
}
