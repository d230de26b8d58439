/* A plain C implementation of the paper's closed loop, the yardstick of abslab's compiled core.
 *
 * Written independently of abslab's source from the equations in docs/paper.md: the Inteco
 * rig (eqs. (1)-(4), stiction at rest), the magic-formula friction curve, the PD law with a
 * filtered derivative, the 3x3 Takagi-Sugeno network, the sliding-mode learning law
 * (16)-(18) with its guard and projections and the freeze under saturation, the common
 * integrating block with conditional integration, and one classical RK4 step per sample.
 * It records nothing per sample; it accumulates the slip IAE, as a metrics-only run does.
 *
 * Usage: paper_loop SPEED T_MAX SLIP_REF REPEATS B C D E
 * Prints: samples stop_time distance iae best_seconds median_seconds
 */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#define NI 3
#define NJ 3
#define NTHETA (2 * NI + 2 * NJ + NI * NJ)

typedef struct { double r1, r2, j1, j2, d1, d2, m10, m20, mg, l, sphi, cphi; } Rig;
typedef struct { double b, c, d, e; } Curve;

static double mu_mf(const Curve *cv, double lam) {
    if (lam < 0.0) lam = 0.0;
    if (lam > 1.0) lam = 1.0;
    double z = cv->b * lam;
    return cv->d * sin(cv->c * atan(z - cv->e * (z - atan(z))));
}

/* slip and friction direction from the two rim speeds (braking, driving, at rest) */
static void slip_sign(double vc, double vw, double *lam, double *sg) {
    if (vc < 0.0 || vw < 0.0) {
        double diff = vc - vw;
        *lam = 1.0; *sg = diff > 0 ? 1.0 : (diff < 0 ? -1.0 : 0.0);
    } else if (vc >= vw) {
        if (vc < 1e-9) { *lam = 0.0; *sg = 0.0; }
        else { *lam = (vc - vw) / vc; *sg = 1.0; }
    } else { *lam = (vw - vc) / vw; *sg = -1.0; }
}

/* derivatives of (w1, w2, s) under brake torque m1; returns slip through *lam_out */
static void rig_rhs(const Rig *p, const Curve *cv, double w1, double w2, double m1,
                    double *dw1, double *dw2, double *ds, double *lam_out) {
    double w1p = w1 > 0.0 ? w1 : 0.0, w2p = w2 > 0.0 ? w2 : 0.0;
    double lam, sg;
    slip_sign(p->r2 * w2, p->r1 * w1p, &lam, &sg);
    double mu = sg * mu_mf(cv, lam);
    double den = p->l * (p->sphi - mu * p->cphi), floor_ = 0.05 * p->l * p->sphi;
    if (den < floor_) den = floor_;
    int stuck = 0;
    double ft;
    if (w1 <= 0.0) {
        double d2_ = den - mu * p->r1;
        if (d2_ < floor_) d2_ = floor_;
        double fn_stuck = p->mg / d2_;
        if (mu * fn_stuck * p->r1 <= m1 + p->m10) { stuck = 1; ft = mu * fn_stuck; }
    }
    if (!stuck) {
        double fn = (p->mg + m1 + p->m10 + p->d1 * w1p) / den;
        if (fn < 0.0) fn = 0.0;
        ft = mu * fn;
    }
    *dw1 = stuck ? 0.0 : (ft * p->r1 - p->d1 * w1p - (p->m10 + m1)) / p->j1;
    double drive2 = -ft * p->r2 - p->d2 * w2p;
    if (w2 > 0.0) *dw2 = (drive2 - p->m20) / p->j2;
    else if (fabs(drive2) > p->m20) *dw2 = (drive2 - copysign(p->m20, drive2)) / p->j2;
    else *dw2 = 0.0;
    *ds = p->r2 * w2p;
    *lam_out = lam;
}

typedef struct {
    double kp, kd, kout, kint, af, esc, desc;
    double law_alpha, eps, smin, bsig, bc, bf;
    double theta[NTHETA];
    double e_prev, de, x2_prev, integral;
    int have_prev;
} Ctl;

static double sgn(double x) { return x > 0 ? 1.0 : (x < 0 ? -1.0 : 0.0); }

/* normalized firing strengths: product of Gaussians exp(-((x-c)/s)^2), shifted for safety */
static void firing(const double *th, double x1, double x2, double *wb, double *a, double *b) {
    double amin = INFINITY, bmin = INFINITY, eb[NJ], tot = 0.0;
    for (int i = 0; i < NI; i++) { a[i] = (x1 - th[i]) / th[NI + i]; if (a[i] * a[i] < amin) amin = a[i] * a[i]; }
    for (int j = 0; j < NJ; j++) { b[j] = (x2 - th[2 * NI + j]) / th[2 * NI + NJ + j]; if (b[j] * b[j] < bmin) bmin = b[j] * b[j]; }
    for (int j = 0; j < NJ; j++) eb[j] = exp(-(b[j] * b[j] - bmin));
    for (int i = 0; i < NI; i++) {
        double ea = exp(-(a[i] * a[i] - amin));
        for (int j = 0; j < NJ; j++) { wb[i * NJ + j] = ea * eb[j]; tot += wb[i * NJ + j]; }
    }
    for (int n = 0; n < NI * NJ; n++) wb[n] /= tot;
}

static double control(Ctl *c, double slip, double ref, double ts, double lo, double hi) {
    double e = ref - slip;
    if (c->have_prev) c->de = c->af * c->de + (1.0 - c->af) * (e - c->e_prev) / ts;
    c->e_prev = e; c->have_prev = 1;
    double de = c->de, tau_c = c->kd * de + c->kp * e;
    double x1 = e / c->esc, x2 = de / c->desc, wb[NI * NJ], a[NI], b[NJ];
    firing(c->theta, x1, x2, wb, a, b);
    double tau_n = 0.0;
    for (int n = 0; n < NI * NJ; n++) tau_n += c->theta[2 * NI + 2 * NJ + n] * wb[n];
    double tau = tau_c - tau_n, integ = c->integral + ts * tau;
    double u = c->kout * tau + c->kint * integ;
    int sat_hi = u > hi, sat_lo = u < lo;
    if ((sat_hi && tau > 0.0) || (sat_lo && tau < 0.0)) { integ = c->integral; u = c->kout * tau + c->kint * integ; }
    c->integral = integ;
    c->x2_prev = x2;
    if ((sat_hi && tau_c > 0.0) || (sat_lo && tau_c < 0.0)) return u;  /* learning frozen */
    double g = c->law_alpha * sgn(tau_c), rate[NTHETA], *th = c->theta;
    for (int inp = 0; inp < 2; inp++) {
        int n = inp == 0 ? NI : NJ, c0 = inp == 0 ? 0 : 2 * NI, s0 = inp == 0 ? NI : 2 * NI + NJ;
        double x = inp == 0 ? x1 : x2;
        for (int k = 0; k < n; k++) {
            double d = x - th[c0 + k];
            if (fabs(d) < c->eps) d = d >= 0.0 ? c->eps : -c->eps;
            rate[c0 + k] = -g / th[s0 + k];
            rate[s0 + k] = -g / d;
        }
    }
    double ww = 0.0;
    for (int n = 0; n < NI * NJ; n++) ww += wb[n] * wb[n];
    for (int n = 0; n < NI * NJ; n++) rate[2 * NI + 2 * NJ + n] = -g / ww * wb[n];
    for (int m = 0; m < NTHETA; m++) th[m] += ts * rate[m];
    for (int k = 0; k < NI + NJ; k++) {
        int ci = k < NI ? k : 2 * NI + (k - NI), si = k < NI ? NI + k : 2 * NI + NJ + (k - NI);
        if (th[si] < c->smin) th[si] = c->smin;
        if (th[si] > c->bsig) th[si] = c->bsig;
        if (th[ci] < -c->bc) th[ci] = -c->bc;
        if (th[ci] > c->bc) th[ci] = c->bc;
    }
    for (int n = 2 * NI + 2 * NJ; n < NTHETA; n++) {
        if (th[n] < -c->bf) th[n] = -c->bf;
        if (th[n] > c->bf) th[n] = c->bf;
    }
    return u;
}

static void init_ctl(Ctl *c, double ts) {
    double tf = 0.002;
    *c = (Ctl){.kp = 1.0, .kd = 0.02, .kout = 30.0, .kint = 1000.0, .af = tf / (tf + ts),
               .esc = 0.2, .desc = 5.0, .law_alpha = 10.0, .eps = 1e-3, .smin = 0.05,
               .bsig = 10.0, .bc = 5.0, .bf = 100.0};
    for (int i = 0; i < NI; i++) { c->theta[i] = -1.0 + i; c->theta[NI + i] = 1.0; }
    for (int j = 0; j < NJ; j++) { c->theta[2 * NI + j] = -1.0 + j; c->theta[2 * NI + NJ + j] = 1.0; }
}

typedef struct { long n; double t_end, dist, iae; } Out;

static Out run(double speed, double t_max, double ref, const Curve *cv) {
    const double ts = 5e-4, v_stop = 0.5, lo = 0.0, hi = INFINITY;
    double phi = 65.61 * 3.14159265358979323846 / 180.0;
    Rig p = {0.0995, 0.099, 7.5281e-3, 25.603e-3, 1.2e-4, 2.25e-4, 3e-3, 93e-3, 19.6181, 0.370,
             sin(phi), cos(phi)};
    Ctl c;
    init_ctl(&c, ts);
    double w1 = speed / p.r1, w2 = speed / p.r2, s = 0.0, iae = 0.0;
    long n_max = (long)floor(t_max / ts + 1e-9), k = 0;
    for (;;) {
        if (p.r2 * w2 < v_stop || k == n_max) break;
        double lam, sg;
        slip_sign(p.r2 * w2, p.r1 * w1, &lam, &sg);
        double u = control(&c, lam, ref, ts, lo, hi);
        double m1 = u < lo ? lo : (u > hi ? hi : u);
        iae += fabs(ref - lam) * ts;
        double a1, a2, a3, b1, b2, b3, c1, c2, c3, d1, d2, d3, l;
        rig_rhs(&p, cv, w1, w2, m1, &a1, &a2, &a3, &l);
        rig_rhs(&p, cv, w1 + 0.5 * ts * a1, w2 + 0.5 * ts * a2, m1, &b1, &b2, &b3, &l);
        rig_rhs(&p, cv, w1 + 0.5 * ts * b1, w2 + 0.5 * ts * b2, m1, &c1, &c2, &c3, &l);
        rig_rhs(&p, cv, w1 + ts * c1, w2 + ts * c2, m1, &d1, &d2, &d3, &l);
        w1 += ts / 6.0 * (a1 + 2.0 * b1 + 2.0 * c1 + d1);
        w2 += ts / 6.0 * (a2 + 2.0 * b2 + 2.0 * c2 + d2);
        s += ts / 6.0 * (a3 + 2.0 * b3 + 2.0 * c3 + d3);
        if (w1 < 0.0) w1 = 0.0;
        if (w2 < 0.0) w2 = 0.0;
        k++;
    }
    return (Out){k, k * ts, s, iae};
}

static int cmp(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

int main(int argc, char **argv) {
    if (argc != 9) {
        fprintf(stderr, "usage: %s SPEED T_MAX SLIP_REF REPEATS B C D E\n", argv[0]);
        return 2;
    }
    double speed = atof(argv[1]), t_max = atof(argv[2]), ref = atof(argv[3]);
    int reps = atoi(argv[4]);
    Curve cv = {atof(argv[5]), atof(argv[6]), atof(argv[7]), atof(argv[8])};
    double *times = malloc(sizeof(double) * (size_t)reps);
    Out o = {0};
    for (int r = 0; r < reps; r++) {
        struct timespec t0, t1;
        clock_gettime(CLOCK_MONOTONIC, &t0);
        o = run(speed, t_max, ref, &cv);
        clock_gettime(CLOCK_MONOTONIC, &t1);
        times[r] = (t1.tv_sec - t0.tv_sec) + 1e-9 * (t1.tv_nsec - t0.tv_nsec);
    }
    qsort(times, (size_t)reps, sizeof(double), cmp);
    printf("%ld %.17g %.17g %.17g %.9g %.9g\n", o.n, o.t_end, o.dist, o.iae, times[0],
           times[reps / 2]);
    free(times);
    return 0;
}
