/* The sums of the metrics (3.1)-(3.8) in C (orchestrator/study/metrics.py builds and
   loads it with the engine's builder of the step loop, orchestrator/engine/steploop.py).

   metrics_on_lists in metrics.py, operation for operation: the per-step terms in the
   same order of evaluation (built with -ffp-contract=off: no fused multiply-add), each
   set of terms summed as numpy.sum adds a contiguous float64 array (pairwise_sum in
   metrics.py, numpy's pairwise_sum of loops_utils.h), so the sums are the same to the
   last bit (tests/test_metrics_lean.py). Python makes the metrics from the sums. */

#include <math.h>
#include <stdint.h>
#include <stdlib.h>

enum { S_FR, S_FH, S_FINT, S_F241, S_ER, S_EH, S_ETOTAL, S_ISE, S_ITSE, N_SUMS };

static double pairwise(const double *a, int64_t n) {
    if (n < 8) {
        double res = 0.0;
        for (int64_t i = 0; i < n; i++) res += a[i];
        return res;
    }
    if (n <= 128) {
        double r0 = a[0], r1 = a[1], r2 = a[2], r3 = a[3];
        double r4 = a[4], r5 = a[5], r6 = a[6], r7 = a[7];
        int64_t end = n - n % 8;
        for (int64_t i = 8; i < end; i += 8) {
            r0 += a[i];
            r1 += a[i + 1];
            r2 += a[i + 2];
            r3 += a[i + 3];
            r4 += a[i + 4];
            r5 += a[i + 5];
            r6 += a[i + 6];
            r7 += a[i + 7];
        }
        double res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7));
        for (int64_t i = end; i < n; i++) res += a[i];
        return res;
    }
    int64_t n2 = n / 2;
    n2 -= n2 % 8;
    return pairwise(a, n2) + pairwise(a + n2, n - n2);
}

/* The sums over the steps k = 1 .. n-1 of the n points t, x, x_des, v, F_h, F_r into
   sums[N_SUMS] (the order of the enum): the held |F_r|, |F_h|, |(2.40)|, |(2.41)| times
   dt, |F_r|, |F_h|, |F_r + F_h| times the integral of |v| over the step, the trapezoids
   of (x_des - x)^2 and (t - t0) (x_des - x)^2. Returns 0, or -1 when n < 2 or no memory. */
int phri_metric_sums(const double *t, const double *x, const double *x_des, const double *v,
                     const double *F_h, const double *F_r, int64_t n, double *sums) {
    if (n < 2) return -1;
    const int64_t m = n - 1;
    double *terms = malloc(sizeof(double) * (size_t)m * N_SUMS);
    if (!terms) return -1;
    const double t0 = t[0];
    double e_prev = (x_des[0] - x[0]) * (x_des[0] - x[0]);
    double te_prev = (t[0] - t0) * e_prev;
    for (int64_t i = 0; i < m; i++) {
        const double dt = t[i + 1] - t[i];
        const double a = v[i], b = v[i + 1];
        const double s = fabs(a) + fabs(b);
        const double speed = 0.5 * dt * (a * b < 0.0 ? (a * a + b * b) / s : s);
        const double r = F_r[i + 1], h = F_h[i + 1];
        const double absr = fabs(r), absh = fabs(h);
        const int opposing = h * r <= 0.0;
        const double e = (x_des[i + 1] - x[i + 1]) * (x_des[i + 1] - x[i + 1]);
        const double te = (t[i + 1] - t0) * e;
        terms[S_FR * m + i] = absr * dt;
        terms[S_FH * m + i] = absh * dt;
        terms[S_FINT * m + i] = (opposing ? (absh <= absr ? absh : absr) : 0.0) * dt;
        terms[S_F241 * m + i] = (opposing ? absr : 0.0) * dt;
        terms[S_ER * m + i] = absr * speed;
        terms[S_EH * m + i] = absh * speed;
        terms[S_ETOTAL * m + i] = fabs(r + h) * speed;
        terms[S_ISE * m + i] = dt * (e + e_prev) / 2.0;
        terms[S_ITSE * m + i] = dt * (te + te_prev) / 2.0;
        e_prev = e;
        te_prev = te;
    }
    for (int j = 0; j < N_SUMS; j++) sums[j] = 0.0 + pairwise(terms + j * m, m);
    free(terms);
    return 0;
}
