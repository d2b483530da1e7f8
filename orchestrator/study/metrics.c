/* The sums of the metrics (3.1)-(3.8) in C (orchestrator/study/metrics.py builds and
   loads it with the engine's builder of the step loop, orchestrator/engine/steploop.py).

   metrics_on_lists in metrics.py, operation for operation: the per-step terms in the
   same order of evaluation (built with -ffp-contract=off: no fused multiply-add), each
   set of terms summed as numpy.sum adds a contiguous float64 array (pairwise_sum in
   metrics.py, numpy's pairwise_sum of loops_utils.h), so the sums are the same to the
   last bit (tests/test_metrics_lean.py). Python makes the metrics from the sums. */

#include <math.h>
#include <stdint.h>

enum { S_FR, S_FH, S_FINT, S_F241, S_ER, S_EH, S_ETOTAL, S_ISE, S_ITSE, N_SUMS };

/* The columns of the recorded points: point i of a column at col[i * stride] (stride 1
   for separate arrays; a row-major table's row length for its columns). */
typedef struct {
    const double *t, *x, *x_des, *v, *F_h, *F_r;
    int64_t stride;
} columns;

/* The terms of the sums for the step from point i to point i + 1 (the order of the enum):
   the held |F_r|, |F_h|, |(2.40)|, |(2.41)| times dt, |F_r|, |F_h|, |F_r + F_h| times the
   integral of |v| over the step, the trapezoids of (x_des - x)^2 and (t - t0) (x_des - x)^2,
   each as metrics_on_lists evaluates it. */
static void step_terms(const columns *c, int64_t i, double *term) {
#define AT(col, k) (c->col)[(k) * c->stride]
    const double dt = AT(t, i + 1) - AT(t, i);
    const double a = AT(v, i), b = AT(v, i + 1);
    const double s = fabs(a) + fabs(b);
    const double speed = 0.5 * dt * (a * b < 0.0 ? (a * a + b * b) / s : s);
    const double r = AT(F_r, i + 1), h = AT(F_h, i + 1);
    const double absr = fabs(r), absh = fabs(h);
    const int opposing = h * r <= 0.0;
    const double e0 = (AT(x_des, i) - AT(x, i)) * (AT(x_des, i) - AT(x, i));
    const double e1 = (AT(x_des, i + 1) - AT(x, i + 1)) * (AT(x_des, i + 1) - AT(x, i + 1));
    const double te0 = (AT(t, i) - c->t[0]) * e0, te1 = (AT(t, i + 1) - c->t[0]) * e1;
#undef AT
    term[S_FR] = absr * dt;
    term[S_FH] = absh * dt;
    term[S_FINT] = (opposing ? (absh <= absr ? absh : absr) : 0.0) * dt;
    term[S_F241] = (opposing ? absr : 0.0) * dt;
    term[S_ER] = absr * speed;
    term[S_EH] = absh * speed;
    term[S_ETOTAL] = fabs(r + h) * speed;
    term[S_ISE] = dt * (e1 + e0) / 2.0;
    term[S_ITSE] = dt * (te1 + te0) / 2.0;
}

/* The sums of the terms of the steps lo .. lo + n - 1, each added as numpy.sum adds a
   contiguous array of them (pairwise_sum in metrics.py): fewer than 8 one after the other;
   up to 128 in eight running sums, combined as ((r0 + r1) + (r2 + r3)) + ((r4 + r5) +
   (r6 + r7)), then the remainder; more: the two halves, split at n / 2 rounded down to a
   multiple of 8. The terms are made as they are added, not stored. */
static void pairwise(const columns *c, int64_t lo, int64_t n, double *res) {
    double term[N_SUMS];
    if (n < 8) {
        for (int j = 0; j < N_SUMS; j++) res[j] = 0.0;
        for (int64_t i = lo; i < lo + n; i++) {
            step_terms(c, i, term);
            for (int j = 0; j < N_SUMS; j++) res[j] += term[j];
        }
        return;
    }
    if (n <= 128) {
        double r[N_SUMS][8];
        for (int k = 0; k < 8; k++) {
            step_terms(c, lo + k, term);
            for (int j = 0; j < N_SUMS; j++) r[j][k] = term[j];
        }
        int64_t end = n - n % 8;
        for (int64_t i = 8; i < end; i += 8) {
            for (int k = 0; k < 8; k++) {
                step_terms(c, lo + i + k, term);
                for (int j = 0; j < N_SUMS; j++) r[j][k] += term[j];
            }
        }
        for (int j = 0; j < N_SUMS; j++)
            res[j] = ((r[j][0] + r[j][1]) + (r[j][2] + r[j][3])) +
                     ((r[j][4] + r[j][5]) + (r[j][6] + r[j][7]));
        for (int64_t i = end; i < n; i++) {
            step_terms(c, lo + i, term);
            for (int j = 0; j < N_SUMS; j++) res[j] += term[j];
        }
        return;
    }
    int64_t n2 = n / 2;
    n2 -= n2 % 8;
    double left[N_SUMS], right[N_SUMS];
    pairwise(c, lo, n2, left);
    pairwise(c, lo + n2, n - n2, right);
    for (int j = 0; j < N_SUMS; j++) res[j] = left[j] + right[j];
}

/* The sums over the steps k = 1 .. n-1 of the n points t, x, x_des, v, F_h, F_r (point i
   of each at [i * stride]) into sums[N_SUMS] (the order of the enum). Returns 0, or -1
   when n < 2. */
int phri_metric_sums(const double *t, const double *x, const double *x_des, const double *v,
                     const double *F_h, const double *F_r, int64_t n, int64_t stride,
                     double *sums) {
    if (n < 2) return -1;
    const columns c = {t, x, x_des, v, F_h, F_r, stride};
    double res[N_SUMS];
    pairwise(&c, 0, n - 1, res);
    for (int j = 0; j < N_SUMS; j++) sums[j] = 0.0 + res[j];
    return 0;
}
