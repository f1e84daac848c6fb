/* Radau IIA (order 5, 3 stages) for M(q) qdd = f(q, qd, u(t)) with step-size control.
 *
 * Compiled by flexmanip/integrators/radau.py together with the CasADi-generated C of
 * fm_resid(x, u, a) -> M(q) a - f(x, u) (M a as a directional derivative, not the
 * dense M) and fm_mass(q) -> M (dense, once per step for the iteration matrix),
 * and called through ctypes.
 *
 * Unknowns: the stage accelerations A_i of the free coordinates (index set F);
 * the coordinates in P are prescribed (theta, theta_dot, theta_ddot from the
 * table).  Stage velocities and positions follow from the Butcher matrix a:
 *     V_i = v + h sum_j a_ij A_j,   Q_i = q + h sum_j a_ij V_j.
 * Simplified Newton with the iteration matrix I (x) M0 + h a (x) C + h^2 a^2 (x) K
 * (M0 = M at the step start, K, C constant), decoupled by the eigenvectors of a
 * into one real and one complex nf x nf system (Hairer & Wanner, RADAU5).
 * Error estimate: RADAU5's embedded order-3 estimate, filtered by
 * (I - h g0 J)^-1 so that it stays bounded for the stiff (unresolved) modes.
 * The torque/motion is a piecewise-linear table (duplicate knots = jumps), or a
 * cubic Hermite one (values and slopes) for smooth inputs;
 * steps end on the breakpoints.  Output on the grid tout by the collocation
 * polynomial.
 */
#include <complex.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

typedef long long int casadi_int;
int fm_resid(const double **arg, double **res, casadi_int *iw, double *w, int mem);
int fm_mass(const double **arg, double **res, casadi_int *iw, double *w, int mem);

/* status codes (structural.py maps them to messages) */
#define ST_SUCCESS 0
#define ST_MAX_STEPS 1
#define ST_STEP_SMALL 2
#define ST_NONFINITE 3
#define ST_BLOW_UP 4
#define ST_SINGULAR 5
#define ST_NOMEM 6

typedef double complex cplx;

typedef struct {
    int nq, nu, nf, np, ntab, ncol;
    const int *fi, *pi;
    const double *tab_t, *tab_v, *tab_d;   /* tab_d: right- then left-hand slopes (cubic Hermite) or NULL */
    const double **arg;
    double **res;
    casadi_int *iw;
    double *w;
    double *x, *u, *M, *f, *a;   /* full state, input, mass matrix, residual, accelerations */
    long nfev, nmass;
} Sys;

/* table lookup: side < 0 left limit (segment with t_k < t), side > 0 right limit */
static void table(const Sys *s, double t, int side, double *out) {
    int n = s->ntab, lo, hi, k;
    if (n == 1 || t <= s->tab_t[0]) { memcpy(out, s->tab_v, sizeof(double) * s->ncol); return; }
    if (t >= s->tab_t[n - 1] && !(side < 0 && t == s->tab_t[n - 1])) {
        memcpy(out, s->tab_v + (size_t)(n - 1) * s->ncol, sizeof(double) * s->ncol); return;
    }
    lo = 0; hi = n - 1;                       /* invariant: key(lo) true, key(hi) false */
    while (hi - lo > 1) {
        int mid = (lo + hi) / 2;
        int ok = side < 0 ? (s->tab_t[mid] < t) : (s->tab_t[mid] <= t);
        if (ok) lo = mid; else hi = mid;
    }
    k = lo;
    {
        double t0 = s->tab_t[k], t1 = s->tab_t[k + 1], r;
        const double *v0 = s->tab_v + (size_t)k * s->ncol, *v1 = v0 + s->ncol;
        r = (t1 > t0) ? (t - t0) / (t1 - t0) : 1.0;
        if (s->tab_d && t1 > t0) {
            /* slopes from inside the interval: right-hand one at t_k, left-hand one at t_k+1 */
            const double *d0 = s->tab_d + (size_t)k * s->ncol;
            const double *d1 = s->tab_d + ((size_t)s->ntab + k + 1) * s->ncol;
            double dt = t1 - t0, r2 = r * r, r3 = r2 * r;
            double h00 = 2 * r3 - 3 * r2 + 1, h10 = r3 - 2 * r2 + r, h01 = -2 * r3 + 3 * r2, h11 = r3 - r2;
            for (int j = 0; j < s->ncol; j++) out[j] = h00 * v0[j] + h10 * dt * d0[j] + h01 * v1[j] + h11 * dt * d1[j];
        } else {
            for (int j = 0; j < s->ncol; j++) out[j] = v0[j] + r * (v1[j] - v0[j]);
        }
    }
}

/* residual G = (M a - f)_F at (t, qf, vf) with a_P = thdd; Mff = M_FF (nf x nf, row-major) if not NULL */
static int residual(Sys *s, double t, int side, const double *qf, const double *vf, const double *af,
                    double *G, double *Mff) {
    int nq = s->nq, nf = s->nf, np = s->np;
    double tab[512], *tb = tab;
    if (s->ncol > 512) tb = (double *)malloc(sizeof(double) * s->ncol);
    table(s, t, side, tb);
    for (int i = 0; i < nf; i++) {
        s->x[s->fi[i]] = qf[i]; s->x[nq + s->fi[i]] = vf[i]; s->a[s->fi[i]] = af[i];
    }
    for (int k = 0; k < np; k++) {
        s->x[s->pi[k]] = tb[s->nu + k];
        s->x[nq + s->pi[k]] = tb[s->nu + np + k];
        s->a[s->pi[k]] = tb[s->nu + 2 * np + k];
    }
    for (int j = 0; j < s->nu; j++) s->u[j] = tb[j];
    s->arg[0] = s->x; s->arg[1] = s->u; s->arg[2] = s->a;
    s->res[0] = s->f;
    fm_resid(s->arg, s->res, s->iw, s->w, 0);
    s->nfev++;
    int bad = 0;
    for (int i = 0; i < nf; i++) {
        G[i] = s->f[s->fi[i]];
        if (!isfinite(G[i])) bad = 1;
    }
    if (Mff) {
        s->arg[0] = s->x;                     /* q: the first nq entries of x */
        s->res[0] = s->M;
        fm_mass(s->arg, s->res, s->iw, s->w, 0);
        s->nmass++;
        for (int i = 0; i < nf; i++)
            for (int j = 0; j < nf; j++) Mff[i * nf + j] = s->M[s->fi[i] + (size_t)nq * s->fi[j]];
    }
    if (tb != tab) free(tb);
    return bad;
}

/* M_FF at (t, qf) only (prescribed angles from the table) */
static void mass_only(Sys *s, double t, const double *qf, double *Mff) {
    int nq = s->nq, nf = s->nf, np = s->np;
    double tab[512], *tb = tab;
    if (s->ncol > 512) tb = (double *)malloc(sizeof(double) * s->ncol);
    table(s, t, -1, tb);
    for (int i = 0; i < nf; i++) s->x[s->fi[i]] = qf[i];
    for (int k = 0; k < np; k++) s->x[s->pi[k]] = tb[s->nu + k];
    s->arg[0] = s->x;
    s->res[0] = s->M;
    fm_mass(s->arg, s->res, s->iw, s->w, 0);
    s->nmass++;
    for (int i = 0; i < nf; i++)
        for (int j = 0; j < nf; j++) Mff[i * nf + j] = s->M[s->fi[i] + (size_t)nq * s->fi[j]];
    if (tb != tab) free(tb);
}

/* dense LU with partial pivoting, real and complex (row-major, in place) */
static int lu_r(int n, double *A, int *piv) {
    for (int k = 0; k < n; k++) {
        int p = k; double m = fabs(A[k * n + k]);
        for (int i = k + 1; i < n; i++) if (fabs(A[i * n + k]) > m) { m = fabs(A[i * n + k]); p = i; }
        piv[k] = p;
        if (m == 0.0 || !isfinite(m)) return 1;
        if (p != k) for (int j = 0; j < n; j++) { double t = A[k * n + j]; A[k * n + j] = A[p * n + j]; A[p * n + j] = t; }
        double d = 1.0 / A[k * n + k];
        for (int i = k + 1; i < n; i++) {
            double l = A[i * n + k] * d; A[i * n + k] = l;
            if (l != 0.0) for (int j = k + 1; j < n; j++) A[i * n + j] -= l * A[k * n + j];
        }
    }
    return 0;
}
static void sol_r(int n, const double *A, const int *piv, double *b) {
    for (int k = 0; k < n; k++) { int p = piv[k]; if (p != k) { double t = b[k]; b[k] = b[p]; b[p] = t; } }
    for (int i = 0; i < n; i++) { double s = b[i]; for (int j = 0; j < i; j++) s -= A[i * n + j] * b[j]; b[i] = s; }
    for (int i = n - 1; i >= 0; i--) { double s = b[i]; for (int j = i + 1; j < n; j++) s -= A[i * n + j] * b[j]; b[i] = s / A[i * n + i]; }
}
static int lu_c(int n, cplx *A, int *piv) {
    for (int k = 0; k < n; k++) {
        int p = k; double m = cabs(A[k * n + k]);
        for (int i = k + 1; i < n; i++) if (cabs(A[i * n + k]) > m) { m = cabs(A[i * n + k]); p = i; }
        piv[k] = p;
        if (m == 0.0 || !isfinite(m)) return 1;
        if (p != k) for (int j = 0; j < n; j++) { cplx t = A[k * n + j]; A[k * n + j] = A[p * n + j]; A[p * n + j] = t; }
        cplx d = 1.0 / A[k * n + k];
        for (int i = k + 1; i < n; i++) {
            cplx l = A[i * n + k] * d; A[i * n + k] = l;
            if (l != 0.0) for (int j = k + 1; j < n; j++) A[i * n + j] -= l * A[k * n + j];
        }
    }
    return 0;
}
static void sol_c(int n, const cplx *A, const int *piv, cplx *b) {
    for (int k = 0; k < n; k++) { int p = piv[k]; if (p != k) { cplx t = b[k]; b[k] = b[p]; b[p] = t; } }
    for (int i = 0; i < n; i++) { cplx s = b[i]; for (int j = 0; j < i; j++) s -= A[i * n + j] * b[j]; b[i] = s; }
    for (int i = n - 1; i >= 0; i--) { cplx s = b[i]; for (int j = i + 1; j < n; j++) s -= A[i * n + j] * b[j]; b[i] = s / A[i * n + i]; }
}

/* Butcher data of Radau IIA(5) */
static double ca_[3][3], cc[3], g0, dd[3];
static double Tr[3][3], Ti[3][3], TIr[3][3], TIi[3][3];  /* T, T^-1 (real and imaginary parts) */
static cplx lam2;
static double lam1;

static double lagr(int j, double s) {      /* Lagrange basis through cc */
    double v = 1.0;
    for (int k = 0; k < 3; k++) if (k != j) v *= (s - cc[k]) / (cc[j] - cc[k]);
    return v;
}
static double lagr_int(int j, double s) {  /* int_0^s of the basis */
    int a = (j + 1) % 3, b = (j + 2) % 3;
    double d = (cc[j] - cc[a]) * (cc[j] - cc[b]);
    return (s * s * s / 3.0 - (cc[a] + cc[b]) * s * s / 2.0 + cc[a] * cc[b] * s) / d;
}

/*
 * iopt: nq, nu, nf, np, ntab, ncol, nbp, nout, max_steps, sz_arg, sz_res, sz_iw, sz_w, cubic, fixed
 * dopt: rtol, h0, hmax, max_state, kappa, t0
 * butcher: a (9), c (3), g0, dd (3), T real (9), T imag (9), Tinv real (9), Tinv imag (9),
 *          lambda1, Re lambda2, Im lambda2
 * info (out): n_out reached, t reached, steps, accepted, rejected, fevals, lu, newton its, h last,
 *             difference Jacobians, mass-matrix evaluations
 */
int fm_radau(const long long *iopt, const double *dopt, const double *butcher,
             const int *fi, const int *pi, const double *Kff, const double *Cff,
             const double *tab_t, const double *tab_v, const double *tab_d, const double *bp, const double *tout,
             const double *x0, const double *atol, double *xout, double *info) {
    int nq = (int)iopt[0], nu = (int)iopt[1], nf = (int)iopt[2], np = (int)iopt[3];
    int ntab = (int)iopt[4], ncol = (int)iopt[5], nbp = (int)iopt[6], nout = (int)iopt[7];
    long max_steps = (long)iopt[8];
    int fixed = (int)iopt[14];                 /* fixed steps h = hmax, no error test (order tests) */
    double rtol = dopt[0], h = dopt[1], hmax = dopt[2], max_state = dopt[3], kappa = dopt[4];
    int n2 = 2 * nf, status = ST_SUCCESS;
    {
        const double *b = butcher;
        for (int i = 0; i < 3; i++) for (int j = 0; j < 3; j++) ca_[i][j] = b[3 * i + j];
        b += 9; for (int i = 0; i < 3; i++) cc[i] = b[i];
        b += 3; g0 = b[0]; b += 1; for (int i = 0; i < 3; i++) dd[i] = b[i];
        b += 3; for (int i = 0; i < 9; i++) Tr[i / 3][i % 3] = b[i];
        b += 9; for (int i = 0; i < 9; i++) Ti[i / 3][i % 3] = b[i];
        b += 9; for (int i = 0; i < 9; i++) TIr[i / 3][i % 3] = b[i];
        b += 9; for (int i = 0; i < 9; i++) TIi[i / 3][i % 3] = b[i];
        b += 9; lam1 = b[0]; lam2 = b[1] + I * b[2];
    }
    Sys s;
    s.nq = nq; s.nu = nu; s.nf = nf; s.np = np; s.ntab = ntab; s.ncol = ncol;
    s.fi = fi; s.pi = pi; s.tab_t = tab_t; s.tab_v = tab_v; s.tab_d = (iopt[13] ? tab_d : NULL); s.nfev = 0; s.nmass = 0;
    s.arg = (const double **)calloc((size_t)iopt[9] + 1, sizeof(double *));
    s.res = (double **)calloc((size_t)iopt[10] + 1, sizeof(double *));
    s.iw = (casadi_int *)calloc((size_t)iopt[11] + 1, sizeof(casadi_int));
    s.w = (double *)calloc((size_t)iopt[12] + 1, sizeof(double));
    s.x = (double *)calloc((size_t)2 * nq, sizeof(double));
    s.u = (double *)calloc((size_t)nu + 1, sizeof(double));
    s.M = (double *)calloc((size_t)nq * nq, sizeof(double));
    s.f = (double *)calloc((size_t)nq, sizeof(double));
    s.a = (double *)calloc((size_t)nq, sizeof(double));
    size_t nn = (size_t)nf * nf;
    double *M0 = malloc(sizeof(double) * nn), *Mnew = malloc(sizeof(double) * nn);
    double *E1 = malloc(sizeof(double) * nn), *LS = malloc(sizeof(double) * nn);
    double *Kc = malloc(sizeof(double) * nn), *Cc = malloc(sizeof(double) * nn);
    cplx *E2 = malloc(sizeof(cplx) * nn);
    int *p1 = malloc(sizeof(int) * (nf + 1)), *p2 = malloc(sizeof(int) * (nf + 1));
    double *q = malloc(sizeof(double) * nf), *v = malloc(sizeof(double) * nf), *an = malloc(sizeof(double) * nf);
    double *A = malloc(sizeof(double) * 3 * nf), *Aold = malloc(sizeof(double) * 3 * nf);
    double *Q = malloc(sizeof(double) * 3 * nf), *V = malloc(sizeof(double) * 3 * nf);
    double *G = malloc(sizeof(double) * 3 * nf), *dA = malloc(sizeof(double) * 3 * nf);
    double *w1 = malloc(sizeof(double) * nf), *rq = malloc(sizeof(double) * nf), *rv = malloc(sizeof(double) * nf);
    cplx *w2 = malloc(sizeof(cplx) * nf);
    double *sc = malloc(sizeof(double) * n2);
    double *tmp = malloc(sizeof(double) * nf), *scr = malloc(sizeof(double) * 3 * nf);
    if (!s.arg || !s.res || !s.iw || !s.w || !s.x || !s.u || !s.M || !s.f || !s.a || !M0 || !Mnew || !E1 || !LS || !Kc || !Cc || !E2 || !p1 ||
        !p2 || !q || !v || !an || !A || !Aold || !Q || !V || !G || !dA || !w1 || !rq || !rv || !w2 || !sc || !tmp || !scr) {
        status = ST_NOMEM; goto done;
    }
    double t = tout[0], tend = tout[nout - 1];
    double uround = 2.2e-16;
    long nsteps = 0, nacc = 0, nrej = 0, nlu = 0, nnewt = 0, steps_at_out = 0;
    int iout = 1, ibp = 0;
    memcpy(q, x0, sizeof(double) * nf);
    memcpy(v, x0 + nf, sizeof(double) * nf);
    memcpy(Kc, Kff, sizeof(double) * nn);     /* iteration-matrix stiffness and damping: the springs, */
    memcpy(Cc, Cff, sizeof(double) * nn);     /* refreshed by differences when Newton converges slowly */
    int need_jac = 0, jac_fresh = 0;
    long njac = 0;
    memcpy(xout, x0, sizeof(double) * n2);
    while (ibp < nbp && bp[ibp] <= t) ibp++;

    /* initial acceleration (right limit of the input) */
    memset(tmp, 0, sizeof(double) * nf);
    if (residual(&s, t, +1, q, v, tmp, G, M0)) { status = ST_NONFINITE; goto done; }
    memcpy(E1, M0, sizeof(double) * nn);
    if (lu_r(nf, E1, p1)) { status = ST_SINGULAR; goto done; }
    for (int i = 0; i < nf; i++) an[i] = -G[i];
    sol_r(nf, E1, p1, an);
    for (int i = 0; i < 3; i++) memcpy(A + i * nf, an, sizeof(double) * nf);

    double hmin = 1e-14 * (fabs(tend) + fabs(t) + 1.0);
    double eta_old = 1.0;
    int first = 1, rejected = 0, have_prev = 0;
    int lu_valid = 0, m0_fresh = 1, since_lu = 0;   /* M0 is fresh from the initial acceleration */
    double h_lu = 0.0, theta_last = 1.0;
    double h_prev = h;
    if (h > hmax) h = hmax;
    while (t < tend) {
        if (nsteps - steps_at_out >= max_steps) { status = ST_MAX_STEPS; break; }   /* per output interval */
        double tstop = (ibp < nbp && bp[ibp] < tend) ? bp[ibp] : tend;
        int hit = 0;
        /* keep the factorised iteration matrix if the controller asks for a step only slightly
           longer (RADAU5's quot1/quot2 = 1/1.2), Newton contracted fast and it is recent */
        if (lu_valid && !need_jac && h >= h_lu && h <= 1.2 * h_lu && since_lu < 10 && theta_last < 0.1)
            h = h_lu;
        double h_free = h;                 /* the step the controller asked for */
        if (t + h >= tstop - 1e-12 * fabs(tstop) || t + 1.05 * h >= tstop) { h = tstop - t; hit = 1; }
        if (h < hmin) { status = ST_STEP_SMALL; break; }
        nsteps++;
        /* predictor: extrapolate the last collocation polynomial of the accelerations */
        if (have_prev) {
            for (int i = 0; i < 3; i++) {
                double sN = 1.0 + cc[i] * h / h_prev, l0 = lagr(0, sN), l1 = lagr(1, sN), l2 = lagr(2, sN);
                for (int k = 0; k < nf; k++) A[i * nf + k] = l0 * Aold[k] + l1 * Aold[nf + k] + l2 * Aold[2 * nf + k];
            }
        } else {
            for (int i = 0; i < 3; i++) memcpy(A + i * nf, an, sizeof(double) * nf);
        }
        if (need_jac && !jac_fresh) {
            /* dG/dq and dG/dv of G = M a - f at (t, q, v, a_n) by forward differences (2 nf + 1 calls) */
            int bad = residual(&s, t, +1, q, v, an, rq, NULL);
            for (int j = 0; j < nf && !bad; j++) {
                double d = 1.5e-8 * fmax(1.0, fabs(q[j])), keep = q[j];
                q[j] = keep + d;
                bad |= residual(&s, t, +1, q, v, an, rv, NULL);
                q[j] = keep;
                for (int i = 0; i < nf; i++) Kc[i * nf + j] = (rv[i] - rq[i]) / d;
                d = 1.5e-8 * fmax(1.0, fabs(v[j])); keep = v[j];
                v[j] = keep + d;
                bad |= residual(&s, t, +1, q, v, an, rv, NULL);
                v[j] = keep;
                for (int i = 0; i < nf; i++) Cc[i * nf + j] = (rv[i] - rq[i]) / d;
            }
            if (bad) { memcpy(Kc, Kff, sizeof(double) * nn); memcpy(Cc, Cff, sizeof(double) * nn); }
            njac++;
            jac_fresh = 1;
        }
        int reuse = lu_valid && !need_jac && h == h_lu && !fixed;
        need_jac = 0;
        if (reuse) {
            since_lu++;
        } else {
            /* iteration matrices with M at the step start */
            if (!m0_fresh) mass_only(&s, t, q, M0);
            for (size_t k = 0; k < nn; k++) {
                E1[k] = M0[k] + h * lam1 * Cc[k] + h * h * lam1 * lam1 * Kc[k];
                E2[k] = M0[k] + h * lam2 * Cc[k] + h * h * lam2 * lam2 * Kc[k];
            }
            nlu++;
            if (lu_r(nf, E1, p1) || lu_c(nf, E2, p2)) { status = ST_SINGULAR; break; }
            lu_valid = 1; h_lu = h; since_lu = 0; m0_fresh = 1;
        }
        for (int i = 0; i < nf; i++) {
            sc[i] = atol[i] + rtol * fabs(q[i]);
            sc[nf + i] = atol[nf + i] + rtol * fabs(v[i]);
        }
        /* simplified Newton */
        int conv = 0, fail = 0;
        double dn_old = 0.0, theta = 0.0, eta = pow(fmax(eta_old, uround), 0.8);
        int maxit = fixed ? 40 : 7;           /* fixed steps: converge whatever it costs */
        for (int it = 0; it < maxit; it++) {
            for (int i = 0; i < 3; i++)
                for (int k = 0; k < nf; k++) {
                    double sv = 0.0;
                    for (int j = 0; j < 3; j++) sv += ca_[i][j] * A[j * nf + k];
                    V[i * nf + k] = v[k] + h * sv;
                }
            for (int i = 0; i < 3; i++)
                for (int k = 0; k < nf; k++) {
                    double sq = 0.0;
                    for (int j = 0; j < 3; j++) sq += ca_[i][j] * V[j * nf + k];
                    Q[i * nf + k] = q[k] + h * sq;
                }
            int bad = 0;
            for (int i = 0; i < 3; i++)
                bad |= residual(&s, t + cc[i] * h, -1, Q + i * nf, V + i * nf, A + i * nf, G + i * nf, NULL);
            if (bad) { fail = 2; break; }
            nnewt++;
            /* transform, solve, transform back */
            for (int k = 0; k < nf; k++) {
                double g1 = G[k], g2 = G[nf + k], g3 = G[2 * nf + k];
                w1[k] = TIr[0][0] * g1 + TIr[0][1] * g2 + TIr[0][2] * g3;
                w2[k] = (TIr[1][0] + I * TIi[1][0]) * g1 + (TIr[1][1] + I * TIi[1][1]) * g2 +
                        (TIr[1][2] + I * TIi[1][2]) * g3;
            }
            sol_r(nf, E1, p1, w1);
            sol_c(nf, E2, p2, w2);
            for (int i = 0; i < 3; i++) {
                cplx t2 = Tr[i][1] + I * Ti[i][1];
                for (int k = 0; k < nf; k++) dA[i * nf + k] = Tr[i][0] * w1[k] + 2.0 * creal(t2 * w2[k]);
            }
            double dn = 0.0;
            for (int i = 0; i < 3; i++)
                for (int k = 0; k < nf; k++) {
                    double sv = 0.0, sq = 0.0;
                    for (int j = 0; j < 3; j++) sv += ca_[i][j] * dA[j * nf + k];
                    for (int j = 0; j < 3; j++) {
                        double sj = 0.0;
                        for (int l = 0; l < 3; l++) sj += ca_[j][l] * dA[l * nf + k];
                        sq += ca_[i][j] * sj;
                    }
                    double ev = h * sv / sc[nf + k], eq = h * h * sq / sc[k];
                    dn += ev * ev + eq * eq;
                }
            for (int k = 0; k < 3 * nf; k++) A[k] -= dA[k];
            dn = sqrt(dn / (6.0 * nf));
            if (!isfinite(dn)) { fail = 2; break; }
            if (it > 0) {
                theta = dn / dn_old;
                if (theta >= 0.99) { fail = 1; break; }
                eta = theta / (1.0 - theta);
            }
            dn_old = dn;
            if (eta * dn <= kappa || dn <= 1e-3 * kappa) { conv = 1; break; }
            if (!fixed && it > 0 && pow(theta, maxit - 1 - it) / (1.0 - theta) * dn > kappa) { fail = 1; break; }
        }
        if (!conv) {
            nrej++;
            if (!jac_fresh) need_jac = 1;     /* first try a fresh iteration matrix, then a smaller step */
            else h *= 0.5;
            rejected = 1;
            have_prev = 0;
            if (fail == 2 && h < hmin) { status = ST_NONFINITE; break; }
            continue;
        }
        eta_old = eta;
        theta_last = theta;
        if (theta > 0.3) need_jac = 1;        /* slow contraction: refresh the matrix for the next step */
        /* final stages from the converged accelerations */
        for (int i = 0; i < 3; i++)
            for (int k = 0; k < nf; k++) {
                double sv = 0.0;
                for (int j = 0; j < 3; j++) sv += ca_[i][j] * A[j * nf + k];
                V[i * nf + k] = v[k] + h * sv;
            }
        for (int i = 0; i < 3; i++)
            for (int k = 0; k < nf; k++) {
                double sq = 0.0;
                for (int j = 0; j < 3; j++) sq += ca_[i][j] * V[j * nf + k];
                Q[i * nf + k] = q[k] + h * sq;
            }
        /* error estimate (RADAU5 ESTRAD, in (q, v) blocks): r = g0 (h F(x_n) + sum dd_i Z_i),
           err = (I - h g0 J)^-1 r with J = [[0, I], [-M^-1 K, -M^-1 C]] */
        double err = 0.0;
        for (int pass = 0; pass < 2; pass++) {
            for (int k = 0; k < nf; k++) {
                double zq = 0.0, zv = 0.0;
                for (int i = 0; i < 3; i++) { zq += dd[i] * (Q[i * nf + k] - q[k]); zv += dd[i] * (V[i * nf + k] - v[k]); }
                rq[k] = g0 * (h * (pass ? v[k] + w1[k] : v[k]) + zq);
                rv[k] = g0 * zv;
            }
            if (pass == 0) {
                for (int k = 0; k < nf; k++) rv[k] += g0 * h * an[k];
            } else {
                /* second filtering (first step or after a rejection): F at x_n + err */
                for (int k = 0; k < nf; k++) { scr[nf + k] = v[k] + w1[k]; scr[k] = q[k] + tmp[k]; }
                double *acc = scr + 2 * nf;
                memset(acc, 0, sizeof(double) * nf);
                if (residual(&s, t, +1, scr, scr + nf, acc, G, NULL)) { err = 1e10; break; }
                /* a(x_n + err) = M0^-1 (-G) with G at zero acceleration */
                memcpy(LS, M0, sizeof(double) * nn);
                int *pp = (int *)malloc(sizeof(int) * (nf + 1));
                if (lu_r(nf, LS, pp)) { free(pp); err = 1e10; break; }
                for (int k = 0; k < nf; k++) acc[k] = -G[k];
                sol_r(nf, LS, pp, acc);
                free(pp);
                for (int k = 0; k < nf; k++) rv[k] += g0 * h * acc[k];
                /* rq already used v + err_v */
            }
            /* solve (M0 + h g0 C + h^2 g0^2 K) yv = M0 rv - h g0 K rq; yq = rq + h g0 yv  (E1 holds its LU) */
            for (int i = 0; i < nf; i++) {
                double sm = 0.0;
                for (int j = 0; j < nf; j++) sm += M0[i * nf + j] * rv[j] - h * g0 * Kc[i * nf + j] * rq[j];
                w1[i] = sm;
            }
            sol_r(nf, E1, p1, w1);                 /* w1 = yv */
            err = 0.0;
            for (int k = 0; k < nf; k++) {
                double yq = rq[k] + h * g0 * w1[k];
                tmp[k] = yq;                       /* yq kept for the second pass */
                double scq = atol[k] + rtol * fmax(fabs(q[k]), fabs(Q[2 * nf + k]));
                double scv = atol[nf + k] + rtol * fmax(fabs(v[k]), fabs(V[2 * nf + k]));
                err += (yq / scq) * (yq / scq) + (w1[k] / scv) * (w1[k] / scv);
            }
            err = sqrt(err / n2);
            if (!isfinite(err)) err = 1e10;
            if (pass == 0 && err >= 1.0 && (first || rejected)) continue;   /* filter once more */
            break;
        }
        if (fixed) err = 0.0;
        double fac = 0.9 * pow(fmax(err, 1e-10), -0.25);
        if (err <= 1.0) {
            /* accept */
            double told = t;
            t = hit ? tstop : t + h;
            if (hit && tstop == tend) t = tend;
            nacc++;
            jac_fresh = 0;
            /* outputs in (told, t] from the collocation polynomial */
            while (iout < nout && tout[iout] <= t + 1e-12 * fabs(t)) {
                double sN = (tout[iout] - told) / h;
                double b0 = lagr_int(0, sN), b1 = lagr_int(1, sN), b2 = lagr_int(2, sN);
                double *xo = xout + (size_t)iout * n2;
                if (fabs(tout[iout] - t) <= 1e-12 * fabs(t)) {
                    memcpy(xo, Q + 2 * nf, sizeof(double) * nf);
                    memcpy(xo + nf, V + 2 * nf, sizeof(double) * nf);
                } else {
                    for (int k = 0; k < nf; k++) {
                        xo[k] = q[k] + h * (b0 * V[k] + b1 * V[nf + k] + b2 * V[2 * nf + k]);
                        xo[nf + k] = v[k] + h * (b0 * A[k] + b1 * A[nf + k] + b2 * A[2 * nf + k]);
                    }
                }
                iout++;
                steps_at_out = nsteps;
            }
            memcpy(q, Q + 2 * nf, sizeof(double) * nf);
            memcpy(v, V + 2 * nf, sizeof(double) * nf);
            memcpy(an, A + 2 * nf, sizeof(double) * nf);
            memcpy(Aold, A, sizeof(double) * 3 * nf);
            m0_fresh = 0;                  /* M0 is now from an earlier point */
            h_prev = h;
            have_prev = 1;
            int big = 0;
            for (int k = 0; k < nf; k++) if (!(fabs(q[k]) <= max_state && fabs(v[k]) <= max_state)) big = 1;
            if (big) { status = ST_BLOW_UP; break; }
            if (hit && ibp < nbp && t >= bp[ibp]) {
                while (ibp < nbp && bp[ibp] <= t) ibp++;
                /* the input may jump here: acceleration from the right limit, no extrapolation */
                memset(tmp, 0, sizeof(double) * nf);
                if (residual(&s, t, +1, q, v, tmp, G, M0)) { status = ST_NONFINITE; break; }
                m0_fresh = 1; lu_valid = 0;
                memcpy(LS, M0, sizeof(double) * nn);
                if (lu_r(nf, LS, p1)) { status = ST_SINGULAR; break; }
                for (int i = 0; i < nf; i++) an[i] = -G[i];
                sol_r(nf, LS, p1, an);
                have_prev = 0;
            }
            double hn = h * fmin(4.0, fmax(0.2, fac));
            if (rejected) hn = fmin(hn, h);
            if (hit && !rejected) hn = fmax(hn, h_free);   /* a shortened step says little about the next one */
            h = fixed ? hmax : fmin(hn, hmax);
            first = 0; rejected = 0;
        } else {
            nrej++;
            h *= (first ? 0.1 : fmax(0.2, fac));
            rejected = 1;
        }
    }
done:
    info[0] = iout; info[1] = t; info[2] = nsteps; info[3] = nacc; info[4] = nrej;
    info[5] = (double)s.nfev; info[6] = nlu; info[7] = nnewt; info[8] = h; info[9] = njac;
    info[10] = (double)s.nmass;
    free(s.arg); free(s.res); free(s.iw); free(s.w); free(s.x); free(s.u); free(s.M); free(s.f); free(s.a);
    free(M0); free(Mnew); free(E1); free(LS); free(Kc); free(Cc); free(E2); free(p1); free(p2); free(q); free(v); free(an); free(A); free(Aold);
    free(Q); free(V); free(G); free(dA); free(w1); free(rq); free(rv); free(w2); free(sc); free(tmp); free(scr);
    return status;
}
