/* Single-stance driver of the compiled simulator (see uvg_ros/sim/compiled.py).
 *
 * One call integrates the minimal single-stance state z under held (or compiled-law)
 * torques with Dormand-Prince 8(5,3) -- the step, error norm, step-size control,
 * initial step and dense output of SciPy's DOP853, whose coefficient tables compiled.py
 * writes above this file -- until the end time, the step's time limit, or the first
 * downward zero crossing of a watched guard, located by Brent's method on the dense
 * output (SciPy's brentq, xtol = rtol = 4 eps). Samples on the recording grid come from
 * the same dense output. The model's functions are CasADi-generated C, called through
 * the CasADi calling convention with their own work arrays.
 */
#include <math.h>
#include <stddef.h>
#include <string.h>

typedef long long uvg_int;  /* CasADi's casadi_int */
typedef int (*gen_fn)(const double **arg, double **res, uvg_int *iw, double *w,
                         int mem);

/* A generated function and its work arrays. */
typedef struct {
    gen_fn fn;
    uvg_int *iw;
    double *w;
} cfun;

#define NZ_MAX 16     /* minimal state size (2 x joint angles) */
#define NQ_MAX 8      /* full coordinates */
#define NSIG 7        /* Signals fields, uvg_ros.sim.events */
#define NG_MAX 8      /* watched guards */
#define NSAMPLE(nq) (1 + 2 * (nq) + 4 + 2)  /* t, q, dq, tau, lam */

/* Outcomes (compiled.py names them). */
enum { REACHED = 0, GUARD = 1, START_VIOLATION = 2, NONFINITE_RHS = 3,
       NONFINITE_STATE = 4, NONFINITE_TORQUE = 5, STEP_TOO_SMALL = 6 };

/* What stays fixed over a run of one stance leg. */
typedef struct {
    cfun rhs;          /* (z, u, a) -> dz */
    cfun flow;         /* (z, u, a) -> dz, signals (NSIG), lam (2) */
    cfun reconstruct;  /* (z) -> q, dq (X0 = 0) */
    cfun law;          /* (q, dq) -> tau (4), fn NULL without a compiled controller */
    const double *actuation;  /* nq x 4, row-major: u = B tau */
    int nz, nq, hip_x;
    double slope, rtol, atol, max_step;
    int n_guards, n_checked;  /* guards [n_guards - n_checked, n_guards) are checked
                                 at the start of a phase (the failure guards) */
    const int *guard_signal;
    const double *guard_sign, *guard_limit;
    /* Kneecap kinks: where the cap torque max(0, depth (k - c rate)) switches, its
       derivative jumps; a rejected step that crossed one is retried to end there. */
    int n_kinks;
    int kink_angle[2], kink_rate[2];  /* z indices of each knee's angle and rate */
    double engage, stiffness, damping;  /* rad, N m/rad, N m s/rad^2 */
} problem;

/* One call: state in and out, stop times, torques, recording buffer, result. */
typedef struct {
    double t, t_end, t_limit, x0;
    double *z;          /* nz, in/out */
    double *tau;        /* 4, in/out: the held torques */
    double period;      /* law: > 0 zero-order hold, 0 continuous; ignored without law */
    double t_update;    /* law: next update time, in/out */
    double h_next;      /* in/out: step size to start with (<= 0: SciPy's initial-step
                           choice); out: the controller's proposal at the end */
    double record_dt;   /* <= 0: no recording */
    double *samples;    /* capacity x NSAMPLE(nq) */
    int capacity, count;
    int guard;          /* out: guard index (GUARD, START_VIOLATION) */
    double t_fail;      /* out: time of a non-finite value */
    double signals[NSIG];  /* out: at the returned state */
    long evaluations, steps, rejected;  /* out: statistics, accumulated */
    double *q, *dq;     /* nq each, out: the full state at the returned z (NULL: none) */
} run;

static const double SAFETY = 0.9, MIN_FACTOR = 0.2, MAX_FACTOR = 10.0;

static int finite_all(const double *x, int n) {
    for (int i = 0; i < n; ++i)
        if (!isfinite(x[i])) return 0;
    return 1;
}

static void call(const cfun *f, const double **arg, double **res) {
    f->fn(arg, res, f->iw, f->w, 0);
}

/* Full coordinates of z (the hip moved to the stance foot's X0). */
static void full_state(const problem *p, const run *r, const double *z, double *q, double *dq) {
    const double *arg[1] = {z};
    double *res[2] = {q, dq};
    call(&p->reconstruct, arg, res);
    q[p->hip_x] += r->x0;
}

static void torques_at(const problem *p, const run *r, const double *z, double *tau) {
    double q[NQ_MAX], dq[NQ_MAX];
    full_state(p, r, z, q, dq);
    const double *arg[2] = {q, dq};
    double *res[1] = {tau};
    call(&p->law, arg, res);
}

static void generalised(const problem *p, const double *tau, double *u) {
    for (int i = 0; i < p->nq; ++i) {
        const double *row = p->actuation + 4 * i;
        u[i] = row[0] * tau[0] + row[1] * tau[1] + row[2] * tau[2] + row[3] * tau[3];
    }
}

static int continuous(const problem *p, const run *r) {
    return p->law.fn != NULL && r->period <= 0;
}

/* dz = f(z); 0 when finite. */
static int rhs(const problem *p, run *r, const double *z, const double *u_held, double *dz) {
    double u_now[NQ_MAX], tau[4];
    const double *u = u_held;
    if (continuous(p, r)) {
        torques_at(p, r, z, tau);
        generalised(p, tau, u_now);
        u = u_now;
    }
    const double *arg[3] = {z, u, &p->slope};
    double *res[1] = {dz};
    call(&p->rhs, arg, res);
    r->evaluations++;
    return finite_all(dz, p->nz);
}

/* dz, signals and lam at z (signals, lam, tau_out may be NULL); tau_out: the torques. */
static int flow(const problem *p, run *r, const double *z, const double *u_held,
                const double *tau_held, double *dz, double *signals, double *lam,
                double *tau_out) {
    double u_now[NQ_MAX], tau[4], sig[NSIG], lm[2];
    const double *u = u_held;
    if (continuous(p, r)) {
        torques_at(p, r, z, tau);
        generalised(p, tau, u_now);
        u = u_now;
    } else {
        memcpy(tau, tau_held, sizeof tau);
    }
    const double *arg[3] = {z, u, &p->slope};
    double *res[3] = {dz, signals ? signals : sig, lam ? lam : lm};
    call(&p->flow, arg, res);
    r->evaluations++;
    if (tau_out) memcpy(tau_out, tau, sizeof tau);
    return finite_all(dz, p->nz);
}

static double guard_value(const problem *p, int i, const double *signals) {
    return p->guard_sign[i] * (signals[p->guard_signal[i]] - p->guard_limit[i]);
}

static double rms(const double *x, const double *scale, int n) {
    double s = 0;
    for (int i = 0; i < n; ++i) {
        double v = x[i] / scale[i];
        s += v * v;
    }
    return sqrt(s / n);
}

/* A cap switch estimated nearer a rejected step's start than this fraction of it is
   left to the step-size control (see the retry in phase()). */
#define KINK_MIN_FRACTION 1e-6

/* The cap's switching functions of knee i at y, and their rates given f = dy/dt:
   engage - angle (rate: -angle rate) and k - c rate (rate: -c acceleration). */
static void kink_signals(const problem *p, int i, const double *y, const double *f,
                         double *s, double *ds) {
    s[0] = p->engage - y[p->kink_angle[i]];
    s[1] = p->stiffness - p->damping * y[p->kink_rate[i]];
    ds[0] = -f[p->kink_angle[i]];
    ds[1] = -p->damping * f[p->kink_rate[i]];
}

/* Root in (0, 1) of the cubic Hermite through (0, a, h da) and (1, b, h db), a and b of
   opposite signs (bisection on the cubic: cheap, no evaluations of the model). */
static double hermite_root(double a, double b, double da, double db) {
    double lo = 0, hi = 1;
    for (int it = 0; it < 40; ++it) {
        double x = 0.5 * (lo + hi), x2 = x * x, x3 = x2 * x;
        double v = (2 * x3 - 3 * x2 + 1) * a + (x3 - 2 * x2 + x) * da
                   + (-2 * x3 + 3 * x2) * b + (x3 - x2) * db;
        if ((v > 0) == (a > 0)) lo = x; else hi = x;
    }
    return 0.5 * (lo + hi);
}

/* Fraction of the step of size h from (y, f) to (y_new, f_new) at which the first cap
   torque switch lies, or 1 when none switches. */
static double kink_fraction(const problem *p, double h, const double *y, const double *f,
                            const double *y_new, const double *f_new) {
    double frac = 1.0;
    for (int i = 0; i < p->n_kinks; ++i) {
        double a[2], b[2], da[2], db[2];
        kink_signals(p, i, y, f, a, da);
        kink_signals(p, i, y_new, f_new, b, db);
        int on_a = a[0] > 0 && a[1] > 0, on_b = b[0] > 0 && b[1] > 0;
        if (on_a == on_b) continue;
        for (int j = 0; j < 2; ++j)
            if ((a[j] > 0) != (b[j] > 0))
                frac = fmin(frac, hermite_root(a[j], b[j], h * da[j], h * db[j]));
    }
    return frac;
}

/* SciPy's select_initial_step (order = the error estimator's, 7). */
static int initial_step(const problem *p, run *r, double t0, const double *y0,
                        const double *f0, double t_bound, const double *u, double *h_out) {
    int n = p->nz;
    double interval = fabs(t_bound - t0), scale[NZ_MAX], y1[NZ_MAX], f1[NZ_MAX], diff[NZ_MAX];
    if (interval == 0.0) { *h_out = 0.0; return 1; }
    for (int i = 0; i < n; ++i) scale[i] = p->atol + fabs(y0[i]) * p->rtol;
    double d0 = rms(y0, scale, n), d1 = rms(f0, scale, n), h0;
    h0 = (d0 < 1e-5 || d1 < 1e-5) ? 1e-6 : 0.01 * d0 / d1;
    if (h0 > interval) h0 = interval;
    for (int i = 0; i < n; ++i) y1[i] = y0[i] + h0 * f0[i];
    if (!rhs(p, r, y1, u, f1)) { r->t_fail = t0 + h0; return 0; }
    for (int i = 0; i < n; ++i) diff[i] = f1[i] - f0[i];
    double d2 = rms(diff, scale, n) / h0, h1;
    if (d1 <= 1e-15 && d2 <= 1e-15) h1 = fmax(1e-6, h0 * 1e-3);
    else h1 = pow(0.01 / fmax(d1, d2), 1.0 / (DOP_ERROR_ORDER + 1));
    double h = fmin(100 * h0, h1);
    h = fmin(h, interval);
    *h_out = fmin(h, p->max_step);
    return 1;
}

/* Dense output of the last step: F (7 x nz) as in SciPy's Dop853DenseOutput. */
typedef struct {
    double t_old, h;
    double y_old[NZ_MAX];
    double F[DOP_INTERPOLATOR_POWER][NZ_MAX];
} dense;

static void dense_eval(const dense *d, int n, double t, double *y) {
    double x = (t - d->t_old) / d->h;
    for (int j = 0; j < n; ++j) {
        double v = 0;
        for (int i = 0; i < DOP_INTERPOLATOR_POWER; ++i) {
            v += d->F[DOP_INTERPOLATOR_POWER - 1 - i][j];
            v *= (i % 2 == 0) ? x : 1 - x;
        }
        y[j] = v + d->y_old[j];
    }
}

/* The recording grid of the current segment (one phase). */
typedef struct {
    double t0, dt;
    long next;     /* index of the next sample */
    int first;     /* buffer index of the segment's first sample */
} grid;

static void record(const problem *p, run *r, double t, const double *z, const double *u_held) {
    if (r->count >= r->capacity) return;  /* compiled.py sizes the buffer */
    double *s = r->samples + (long)r->count * NSAMPLE(p->nq);
    double dz[NZ_MAX], sig[NSIG];
    s[0] = t;
    full_state(p, r, z, s + 1, s + 1 + p->nq);
    flow(p, r, z, u_held, r->tau, dz, sig, s + 1 + 2 * p->nq + 4, s + 1 + 2 * p->nq);
    r->count++;
}

/* Samples of the grid in [t_lo, t_hi) from the dense output (or y_lo at t_lo). */
static void record_between(const problem *p, run *r, grid *g, const dense *d, double t_lo,
                           const double *y_lo, double t_hi, const double *u) {
    if (r->record_dt <= 0) return;
    for (;;) {
        double ts = g->t0 + g->next * g->dt;
        if (ts >= t_hi) return;
        double y[NZ_MAX];
        if (ts <= t_lo || d == NULL) memcpy(y, y_lo, sizeof(double) * p->nz);
        else dense_eval(d, p->nz, ts, y);
        record(p, r, ts, y, u);
        g->next++;
    }
}

/* The segment ends at t1: keep the samples the reference recorder's grid has (its
   count is max(1, ceil((t1 - t0) / dt - 1e-9))), so drop any within 1e-9 dt of t1. */
static void close_segment(const problem *p, run *r, const grid *g, double t1) {
    if (r->record_dt <= 0) return;
    while (r->count > g->first + 1) {
        double ts = r->samples[(long)(r->count - 1) * NSAMPLE(p->nq)];
        if (ts < t1 - 1e-9 * g->dt) break;
        r->count--;
    }
}

/* Brent's method (SciPy's brentq) for guard i on the dense output over [a, b]. */
static double guard_root(const problem *p, run *r, const dense *d, const double *u,
                         int i, double a, double b, double fa, double fb) {
    const double xtol = 4 * 2.220446049250313e-16, rtol = xtol;
    double xpre = a, xcur = b, xblk = 0., fpre = fa, fcur = fb, fblk = 0.;
    double spre = 0., scur = 0., sbis, delta, stry, dpre, dblk;
    double y[NZ_MAX], dz[NZ_MAX], sig[NSIG];
    if (fpre == 0) return xpre;
    if (fcur == 0) return xcur;
    for (int it = 0; it < 100; ++it) {
        if (fpre != 0 && fcur != 0 && (signbit(fpre) != signbit(fcur))) {
            xblk = xpre;
            fblk = fpre;
            spre = scur = xcur - xpre;
        }
        if (fabs(fblk) < fabs(fcur)) {
            xpre = xcur; xcur = xblk; xblk = xpre;
            fpre = fcur; fcur = fblk; fblk = fpre;
        }
        delta = (xtol + rtol * fabs(xcur)) / 2;
        sbis = (xblk - xcur) / 2;
        if (fcur == 0 || fabs(sbis) < delta) return xcur;
        if (fabs(spre) > delta && fabs(fcur) < fabs(fpre)) {
            if (xpre == xblk) {
                stry = -fcur * (xcur - xpre) / (fcur - fpre);
            } else {
                dpre = (fpre - fcur) / (xpre - xcur);
                dblk = (fblk - fcur) / (xblk - xcur);
                stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre));
            }
            if (2 * fabs(stry) < fmin(fabs(spre), 3 * fabs(sbis) - delta)) {
                spre = scur;
                scur = stry;
            } else {
                spre = sbis;
                scur = sbis;
            }
        } else {
            spre = sbis;
            scur = sbis;
        }
        xpre = xcur;
        fpre = fcur;
        xcur += fabs(scur) > delta ? scur : (sbis > 0 ? delta : -delta);
        dense_eval(d, p->nz, xcur, y);
        flow(p, r, y, u, r->tau, dz, sig, NULL, NULL);
        fcur = guard_value(p, i, sig);
    }
    return xcur;
}

/* A phase that fails inside the integrator records nothing (as the reference path,
   whose exception leaves the segment unrecorded). */
static int discard(run *r, const grid *g, int outcome) {
    r->count = g->first;
    return outcome;
}

/* One phase: constant torques (or the continuous law) from r->t to t_bound. */
static int phase(const problem *p, run *r, double t_bound) {
    const int n = p->nz;
    double u[NQ_MAX], y[NZ_MAX], f[NZ_MAX], sig[NSIG], g[NG_MAX];
    double K[DOP_N_STAGES_EXTENDED][NZ_MAX];
    generalised(p, r->tau, u);
    double t = r->t;
    memcpy(y, r->z, sizeof(double) * n);
    if (!flow(p, r, y, u, r->tau, f, sig, NULL, NULL)) { r->t_fail = t; return NONFINITE_RHS; }
    memcpy(r->signals, sig, sizeof sig);
    for (int i = 0; i < p->n_guards; ++i) g[i] = guard_value(p, i, sig);
    /* A guard only fires on a crossing: a limit already passed is a failure at once. */
    for (int i = p->n_guards - p->n_checked; i < p->n_guards; ++i)
        if (g[i] < 0) { r->guard = i; return START_VIOLATION; }
    grid gr = {t, r->record_dt, 0, r->count};
    record_between(p, r, &gr, NULL, t, y, nextafter(t, INFINITY), u);  /* the sample at t */
    double h_abs = r->h_next;
    /* A phase that continues the last one (torques changed, state smooth) starts with
       its step size; any other starts as solve_ivp does. */
    if (h_abs <= 0 && !initial_step(p, r, t, y, f, t_bound, u, &h_abs))
        return discard(r, &gr, NONFINITE_RHS);
    const double err_exp = -1.0 / (DOP_ERROR_ORDER + 1);
    double h_unclipped = 0;  /* the last step's size before it was cut to t_bound */
    while (t < t_bound) {
        double min_step = 10 * fabs(nextafter(t, INFINITY) - t);
        if (h_abs > p->max_step) h_abs = p->max_step;
        else if (h_abs < min_step) h_abs = min_step;
        int rejected = 0;
        double t_new, h, y_new[NZ_MAX], f_new[NZ_MAX], sig_new[NSIG];
        for (;;) {
            if (h_abs < min_step) { r->t_fail = t; return discard(r, &gr, STEP_TOO_SMALL); }
            h = h_unclipped = h_abs;
            t_new = t + h;
            if (t_new > t_bound) t_new = t_bound;
            h = t_new - t;
            h_abs = fabs(h);
            memcpy(K[0], f, sizeof(double) * n);
            for (int s = 1; s < DOP_N_STAGES; ++s) {
                double ys[NZ_MAX];
                for (int j = 0; j < n; ++j) {
                    double dy = 0;
                    for (int k = 0; k < s; ++k) dy += K[k][j] * DOP_A[s][k];
                    ys[j] = y[j] + dy * h;
                }
                if (!rhs(p, r, ys, u, K[s])) { r->t_fail = t + DOP_C[s] * h; return discard(r, &gr, NONFINITE_RHS); }
            }
            for (int j = 0; j < n; ++j) {
                double acc = 0;
                for (int k = 0; k < DOP_N_STAGES; ++k) acc += K[k][j] * DOP_B[k];
                y_new[j] = y[j] + h * acc;
            }
            if (!flow(p, r, y_new, u, r->tau, f_new, sig_new, NULL, NULL)) {
                r->t_fail = t_new;
                return discard(r, &gr, NONFINITE_RHS);
            }
            memcpy(K[DOP_N_STAGES], f_new, sizeof(double) * n);
            double e5 = 0, e3 = 0;
            for (int j = 0; j < n; ++j) {
                double scale = p->atol + fmax(fabs(y[j]), fabs(y_new[j])) * p->rtol;
                double a5 = 0, a3 = 0;
                for (int k = 0; k <= DOP_N_STAGES; ++k) {
                    a5 += K[k][j] * DOP_E5[k];
                    a3 += K[k][j] * DOP_E3[k];
                }
                a5 /= scale;
                a3 /= scale;
                e5 += a5 * a5;
                e3 += a3 * a3;
            }
            double error_norm = 0.0;
            if (e5 != 0 || e3 != 0)
                error_norm = h_abs * e5 / sqrt((e5 + 0.01 * e3) * n);
            if (error_norm < 1) {
                double factor = error_norm == 0 ? MAX_FACTOR
                                : fmin(MAX_FACTOR, SAFETY * pow(error_norm, err_exp));
                if (rejected) factor = fmin(1, factor);
                h_abs *= factor;
                break;
            }
            h_abs *= fmax(MIN_FACTOR, SAFETY * pow(error_norm, err_exp));
            r->rejected++;
            if (p->n_kinks) {  /* a cap switch inside: end the retried step at it */
                double frac = kink_fraction(p, h, y, f, y_new, f_new);
                /* (at most 0.99 of the step: a switch estimated at its very end must
                   still shorten it, else the retry repeats the rejected step; and not
                   one at its very start, where the last step ended on it: a retry to
                   that zero distance would fall below the step floor) */
                if (frac > KINK_MIN_FRACTION && frac < 1) h_abs = fmin(frac, 0.99) * fabs(h);
            }
            rejected = 1;
        }
        r->steps++;
        /* Guards that crossed downwards in this step (SciPy's find_active_events). */
        double g_new[NG_MAX];
        int any = 0;
        for (int i = 0; i < p->n_guards; ++i) {
            g_new[i] = guard_value(p, i, sig_new);
            if (g[i] >= 0 && g_new[i] <= 0) any = 1;
        }
        int need_dense = any || (r->record_dt > 0 && gr.t0 + gr.next * gr.dt < t_new);
        dense d;
        if (need_dense) {
            d.t_old = t;
            d.h = h;
            memcpy(d.y_old, y, sizeof(double) * n);
            for (int s = DOP_N_STAGES + 1; s < DOP_N_STAGES_EXTENDED; ++s) {
                const double *a = DOP_A[s], c = DOP_C[s];
                double ys[NZ_MAX];
                for (int j = 0; j < n; ++j) {
                    double dy = 0;
                    for (int k = 0; k < s; ++k) dy += K[k][j] * a[k];
                    ys[j] = y[j] + dy * h;
                }
                if (!rhs(p, r, ys, u, K[s])) { r->t_fail = t + c * h; return discard(r, &gr, NONFINITE_RHS); }
            }
            for (int j = 0; j < n; ++j) {
                double dy = y_new[j] - y[j];
                d.F[0][j] = dy;
                d.F[1][j] = h * f[j] - dy;
                d.F[2][j] = 2 * dy - h * (f_new[j] + f[j]);
                for (int m = 0; m < DOP_INTERPOLATOR_POWER - 3; ++m) {
                    double acc = 0;
                    for (int k = 0; k < DOP_N_STAGES_EXTENDED; ++k) acc += DOP_D[m][k] * K[k][j];
                    d.F[3 + m][j] = h * acc;
                }
            }
        }
        if (any) {
            int fired = -1;
            double t_event = 0;
            for (int i = 0; i < p->n_guards; ++i) {
                if (!(g[i] >= 0 && g_new[i] <= 0)) continue;
                double root = guard_root(p, r, &d, u, i, t, t_new, g[i], g_new[i]);
                if (fired < 0 || root < t_event) { fired = i; t_event = root; }
            }
            record_between(p, r, &gr, &d, t, y, t_event, u);
            close_segment(p, r, &gr, t_event);
            double ze[NZ_MAX], dz[NZ_MAX];
            dense_eval(&d, n, t_event, ze);
            flow(p, r, ze, u, r->tau, dz, r->signals, NULL, NULL);
            r->t = t_event;
            memcpy(r->z, ze, sizeof(double) * n);
            r->guard = fired;
            r->h_next = 0;
            return GUARD;
        }
        record_between(p, r, &gr, need_dense ? &d : NULL, t, y, t_new, u);
        t = t_new;
        memcpy(y, y_new, sizeof(double) * n);
        memcpy(f, f_new, sizeof(double) * n);
        memcpy(g, g_new, sizeof(double) * p->n_guards);
        memcpy(r->signals, sig_new, sizeof sig_new);
    }
    close_segment(p, r, &gr, t);
    /* (a last step cut short to end the phase says little about the next one's) */
    r->h_next = fmax(h_abs, fmin(h_unclipped, p->max_step));
    r->t = t;
    memcpy(r->z, y, sizeof(double) * n);
    if (!finite_all(y, n)) { r->t_fail = t; return NONFINITE_STATE; }
    return REACHED;
}

static int advance(const problem *p, run *r) {
    for (;;) {
        int periodic = p->law.fn != NULL && r->period > 0;
        if (periodic && r->t >= r->t_update - 1e-12) {
            torques_at(p, r, r->z, r->tau);
            if (!finite_all(r->tau, 4)) { r->t_fail = r->t; return NONFINITE_TORQUE; }
            r->t_update = r->t + r->period;
        }
        double t_bound = fmin(r->t_end, r->t_limit);
        if (periodic && r->t_update < t_bound) t_bound = r->t_update;
        int outcome = phase(p, r, t_bound);
        if (outcome != REACHED || !periodic || r->t >= fmin(r->t_end, r->t_limit))
            return outcome;
    }
}

/* Advance from r->t to min(t_end, t_limit) or the first guard crossing; with a
   periodic law, torques are recomputed from the state every period. The full state at
   the end comes with it: the caller needs it every control period, and one more
   Python call into the reconstruction cost more than the rest of the call's Python. */
int uvg_advance(const problem *p, run *r) {
    int outcome = advance(p, r);
    if (r->q != NULL) full_state(p, r, r->z, r->q, r->dq);
    return outcome;
}

/* The layout compiled.py mirrors in ctypes, as (name, value) pairs: the structs' sizes
   and every field's offset, the array bounds and the outcome codes. compiled.py compares
   them with its own at load, so a field added, removed, retyped or reordered on one side
   only is an error naming it, not memory read at the wrong place. */
typedef struct {
    const char *name;
    long value;
} layout_entry;

#define SIZE(type) {"sizeof(" #type ")", (long)sizeof(type)}
#define AT(type, field) {#type "." #field, (long)offsetof(type, field)}
#define CONSTANT(name) {#name, (long)(name)}

static const layout_entry LAYOUT[] = {
    SIZE(uvg_int), SIZE(cfun), SIZE(problem), SIZE(run),
    AT(cfun, fn), AT(cfun, iw), AT(cfun, w),
    AT(problem, rhs), AT(problem, flow), AT(problem, reconstruct), AT(problem, law),
    AT(problem, actuation), AT(problem, nz), AT(problem, nq), AT(problem, hip_x),
    AT(problem, slope), AT(problem, rtol), AT(problem, atol), AT(problem, max_step),
    AT(problem, n_guards), AT(problem, n_checked), AT(problem, guard_signal),
    AT(problem, guard_sign), AT(problem, guard_limit), AT(problem, n_kinks),
    AT(problem, kink_angle), AT(problem, kink_rate), AT(problem, engage),
    AT(problem, stiffness), AT(problem, damping),
    AT(run, t), AT(run, t_end), AT(run, t_limit), AT(run, x0), AT(run, z), AT(run, tau),
    AT(run, period), AT(run, t_update), AT(run, h_next), AT(run, record_dt),
    AT(run, samples), AT(run, capacity), AT(run, count), AT(run, guard), AT(run, t_fail),
    AT(run, signals), AT(run, evaluations), AT(run, steps), AT(run, rejected), AT(run, q),
    AT(run, dq),
    CONSTANT(NZ_MAX), CONSTANT(NQ_MAX), CONSTANT(NSIG), CONSTANT(NG_MAX),
    {"NSAMPLE(0)", NSAMPLE(0)}, {"NSAMPLE(1)", NSAMPLE(1)},
    CONSTANT(REACHED), CONSTANT(GUARD), CONSTANT(START_VIOLATION), CONSTANT(NONFINITE_RHS),
    CONSTANT(NONFINITE_STATE), CONSTANT(NONFINITE_TORQUE), CONSTANT(STEP_TOO_SMALL),
};

int uvg_layout_count(void) { return (int)(sizeof(LAYOUT) / sizeof(LAYOUT[0])); }

const char *uvg_layout_name(int i) { return LAYOUT[i].name; }

long uvg_layout_value(int i) { return LAYOUT[i].value; }
