/* The haptic controller in C, operation by operation like controller_fmu/core.
 *
 * Every expression keeps the Python one's operand order and grouping (Python
 * evaluates a + b + c as (a + b) + c, as C does), min/max are written as the
 * comparisons Python's make, and sums over matrix rows add from 0.0 in index order
 * like linalg.dot. See haptic_controller.h.
 */
#include "haptic_controller.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "phri_controller_generated.h"

/* out (ra x cb) = a (ra x ca) @ b (ca x cb), row-major, like linalg.matmul: each
 * element the products added one by one from 0.0 in index order (linalg.dot) */
static void matmul(const double *a, int ra, int ca, const double *b, int cb, double *out)
{
    double tmp[9];
    for (int i = 0; i < ra; i++)
        for (int j = 0; j < cb; j++) {
            double total = 0.0;
            for (int k = 0; k < ca; k++)
                total += a[i * ca + k] * b[k * cb + j];
            tmp[i * cb + j] = total;
        }
    memcpy(out, tmp, (size_t)(ra * cb) * sizeof(double));
}

/* -- observer.py ------------------------------------------------------------ */

/* steady_state_gain: iterate (2.19)-(2.21) until K converges; the iteration count, or
 * 0 when it did not converge in PHRC_RICCATI_MAX_ITER, -1 for a division by zero */
static long steady_state_gain(const double A[3][3], const double C[3], const double Q[3][3],
                              double R, double K[3])
{
    double P_post[9] = {1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0}; /* identity(3) */
    double At[9], Ct[3], K_old[3];
    int have_old = 0;
    for (int i = 0; i < 3; i++) {
        Ct[i] = C[i];
        for (int j = 0; j < 3; j++)
            At[i * 3 + j] = A[j][i];
    }
    for (long iteration = 1; iteration <= PHRC_RICCATI_MAX_ITER; iteration++) {
        double AP[9], P_prior[9], CP[3], CPC, PC[3], KC[9], IKC[9];
        matmul(&A[0][0], 3, 3, P_post, 3, AP);
        matmul(AP, 3, 3, At, 3, P_prior);
        for (int i = 0; i < 9; i++) /* (2.19): add(..., Q) */
            P_prior[i] = P_prior[i] + Q[i / 3][i % 3];
        matmul(C, 1, 3, P_prior, 3, CP);
        matmul(CP, 1, 3, Ct, 1, &CPC);
        double S = CPC + R; /* innovation variance */
        matmul(P_prior, 3, 3, Ct, 1, PC);
        if (S == 0.0)
            return -1;
        for (int i = 0; i < 3; i++) /* (2.20), C for A */
            K[i] = PC[i] / S;
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++) {
                KC[i * 3 + j] = K[i] * C[j];
                IKC[i * 3 + j] = (i == j ? 1.0 : 0.0) - KC[i * 3 + j]; /* sub(identity, KC) */
            }
        matmul(IKC, 3, 3, P_prior, 3, P_post); /* (2.21), C for A */
        if (have_old) {
            int all = 1;
            for (int i = 0; i < 3 && all; i++) {
                /* abs(a - b) <= tol * max(abs(a), abs(b), 1e-300) */
                double m = fabs(K[i]);
                if (fabs(K_old[i]) > m)
                    m = fabs(K_old[i]);
                if (1e-300 > m)
                    m = 1e-300;
                all = fabs(K[i] - K_old[i]) <= PHRC_RICCATI_TOL * m;
            }
            if (all)
                return iteration;
        }
        memcpy(K_old, K, sizeof K_old);
        have_old = 1;
    }
    return 0;
}

/* -- params.py: ControllerParams.__post_init__ ------------------------------ */

static int check_params(const phrc_params *p, const double *values, char *err, size_t size)
{
    char r[40], r2[40], r3[40];
    for (int i = 0; i < PHRC_N_PARAMS; i++) {
        const char *name = PHRC_PARAM_NAMES[i];
        char rule = PHRC_PARAM_RULES[i];
        double v = values[i];
        if (rule == 'b')
            continue; /* an FMI Boolean is always a Boolean */
        if (!isfinite(v)) {
            snprintf(err, size, "controller parameter '%s' must be finite, got %s; give a "
                     "finite number (unit %s)", name, py_repr(v, r, sizeof r),
                     PHRC_PARAM_UNITS[i][0] ? PHRC_PARAM_UNITS[i] : "1");
            return -1;
        }
        if (rule == 'p' && v <= 0.0) {
            snprintf(err, size, "controller parameter '%s' must be > 0, got %s", name,
                     py_repr(v, r, sizeof r));
            return -1;
        }
        if (rule == 'T' && !(PHRC_MIN_TS <= v && v <= PHRC_MAX_TS)) {
            snprintf(err, size, "controller parameter '%s' must be in [%s, %s] s, got %s", name,
                     PHRC_MIN_TS_G, PHRC_MAX_TS_G, py_repr(v, r, sizeof r));
            return -1;
        }
        if (rule == 'n' && v < 0.0) {
            snprintf(err, size, "controller parameter '%s' must be >= 0, got %s", name,
                     py_repr(v, r, sizeof r));
            return -1;
        }
    }
    if (!(p->b_min <= p->b0 && p->b0 <= p->b_max)) {
        snprintf(err, size, "controller damping bounds must satisfy b_min <= b0 <= b_max, got "
                 "b_min=%s, b0=%s, b_max=%s; widen the bounds", py_repr(p->b_min, r, sizeof r),
                 py_repr(p->b0, r2, sizeof r2), py_repr(p->b_max, r3, sizeof r3));
        return -1;
    }
    if (p->K_RRG_low > p->K_RRG_high) {
        snprintf(err, size, "K_RRG_low (%s) must not exceed K_RRG_high (%s): the robot reacts "
                 "harder when it disagrees (Table 2.2)", py_repr(p->K_RRG_low, r, sizeof r),
                 py_repr(p->K_RRG_high, r2, sizeof r2));
        return -1;
    }
    return 0;
}

/* -- controller.py: HapticController --------------------------------------- */

int phrc_init(phrc_controller *c, const double values[], char *err, size_t size)
{
    memset(c, 0, sizeof *c);
    phrc_params *p = &c->p;
    PHRC_FILL_PARAMS(p, values);
    if (check_params(p, values, err, size) != 0)
        return -1;
    double M = p->M, Ts = p->Ts;
    /* discrete_model (2.11)-(2.15) */
    double b_x = Ts * Ts / (2.0 * M); /* (2.14), position row */
    double b_v = Ts / M;              /* (2.14), velocity row */
    double A[3][3] = {{1.0, Ts, b_x}, {0.0, 1.0, b_v}, {0.0, 0.0, 1.0}};
    memcpy(c->A, A, sizeof A);
    c->B[0] = b_x;
    c->B[1] = b_v;
    c->B[2] = 0.0;
    const double C[3] = {0.0, 1.0, 0.0};
    const double W[3] = {p->W_x, p->W_v, 1.0};
    double Q[3][3]; /* scale(matmul(W, transpose(W)), R_w): W R_w W^T in (2.19) */
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            Q[i][j] = (0.0 + W[i] * W[j]) * p->R_w;
    long it = steady_state_gain(c->A, C, Q, p->R_v, c->K);
    char r1[40], r2[40], r3[40];
    if (it == 0) {
        snprintf(err, size, "observer gain for R_v=%s, R_w=%s, Ts=%s: Riccati iteration did not "
                 "converge in %ld iterations; the observer would be far too slow to follow a "
                 "human force: raise R_w or lower R_v (docs/parameters.md, Observer speed)",
                 py_repr(p->R_v, r1, sizeof r1), py_repr(p->R_w, r2, sizeof r2),
                 py_repr(Ts, r3, sizeof r3), (long)PHRC_RICCATI_MAX_ITER);
        return -1;
    }
    if (it < 0) {
        snprintf(err, size, "the core cannot be built with them: ZeroDivisionError: float "
                 "division by zero");
        return -2;
    }
    c->iterations = it;
    /* (2.33): discrete PI gains of the impedance law */
    c->A_pi = p->Kp + p->Ki * Ts / 2.0;
    c->B_pi = -p->Kp + p->Ki * Ts / 2.0;
    /* predictor input matrix B_d (2.14) */
    c->bd_x = Ts * Ts / (2.0 * M);
    c->bd_v = Ts / M;
    /* first-order low-pass filter on the force rate, exact for a step input */
    c->alpha_dF = p->tau_dF > 0.0 ? 1.0 - exp(-Ts / p->tau_dF) : 1.0;
    phrc_reset(c);
    return 0;
}

void phrc_reset(phrc_controller *c)
{
    memset(&c->s, 0, sizeof c->s);
    c->s.last[PHRC_OUT_K_RRG] = c->p.K_RRG_low;
    c->s.last[PHRC_OUT_B] = c->p.b0;
}

/* fuzzy.py: memberships (positive, zero, negative) of z */
static void memberships(double z, double scale, double mu[3])
{
    double r = z / scale;
    if (r > 1.0)
        r = 1.0;
    else if (r < -1.0)
        r = -1.0;
    else if (r != r) /* NaN: no evidence either way */
        r = 0.0;
    double pos = r > 0.0 ? r : 0.0;
    double neg = r < 0.0 ? -r : 0.0;
    mu[0] = pos;
    mu[1] = 1.0 - pos - neg;
    mu[2] = neg;
}

/* fuzzy.py: IntentionEstimator.__call__, Table 2.1 */
static double intention(const phrc_params *p, double v, double dF_h)
{
    double a[3], b[3];
    memberships(dF_h, p->dF_scale, a);
    memberships(v, p->v_scale, b);
    double num = 0.0, den = 0.0;
    for (int i = 0; i < 3; i++) /* the nine rules, i (dF_h) then j (v), left to right */
        for (int j = 0; j < 3; j++) {
            double w = a[i] * b[j]; /* product inference */
            num = num + w * PHRC_RULES[i][j];
            den = den + w;
        }
    return num / den; /* weighted average of singletons */
}

/* fuzzy.py: robot_reaction_gain, Table 2.2 */
static double robot_reaction_gain(double K_HIG, double v, double F_r_prev, double low,
                                  double high)
{
    double product = v * F_r_prev;
    int disagrees;
    if (K_HIG > 0.0)
        disagrees = product < 0.0;
    else if (K_HIG < 0.0)
        disagrees = product > 0.0;
    else
        disagrees = 0;
    return disagrees ? high : low;
}

int phrc_step(phrc_controller *c, double v_meas, double F_r_meas, char *err, size_t size)
{
    char r[40];
    if (!(isfinite(v_meas) && fabs(v_meas) <= PHRC_MAX_ABS_VELOCITY)) {
        snprintf(err, size, "controller input v_meas must be finite and within +-%s, got %s; "
                 "check the sensor connection and its units", PHRC_MAX_ABS_VELOCITY_G,
                 py_repr(v_meas, r, sizeof r));
        return -1;
    }
    if (!(isfinite(F_r_meas) && fabs(F_r_meas) <= PHRC_MAX_ABS_FORCE)) {
        snprintf(err, size, "controller input F_r_meas must be finite and within +-%s, got %s; "
                 "check the sensor connection and its units", PHRC_MAX_ABS_FORCE_G,
                 py_repr(F_r_meas, r, sizeof r));
        return -1;
    }
    const phrc_params *p = &c->p;
    phrc_state *s = &c->s;
    double Ts = p->Ts;

    /* 1. observer (2.16)-(2.18), KalmanObserver.update */
    double x0 = s->x_post[0], x1 = s->x_post[1], x2 = s->x_post[2];
    double p0 = (0.0 + c->A[0][0] * x0 + c->A[0][1] * x1 + c->A[0][2] * x2) + c->B[0] * F_r_meas;
    double p1 = (0.0 + c->A[1][0] * x0 + c->A[1][1] * x1 + c->A[1][2] * x2) + c->B[1] * F_r_meas;
    double p2 = (0.0 + c->A[2][0] * x0 + c->A[2][1] * x1 + c->A[2][2] * x2) + c->B[2] * F_r_meas;
    double innovation = v_meas - p1; /* (2.17) */
    s->x_post[0] = p0 + c->K[0] * innovation; /* (2.18) */
    s->x_post[1] = p1 + c->K[1] * innovation;
    s->x_post[2] = p2 + c->K[2] * innovation;
    double v_hat = s->x_post[1], F_h_hat = s->x_post[2];
    double raw_rate = s->k > 0 ? (F_h_hat - s->F_h_prev) / Ts : 0.0;
    double dF_h = s->dF_h = s->dF_h + c->alpha_dF * (raw_rate - s->dF_h);
    s->F_h_prev = F_h_hat;

    /* 2. predictor (2.23): next velocity under the current forces */
    double v_next = v_hat + c->bd_v * (F_r_meas + F_h_hat);
    double e = v_next - v_meas; /* (2.30) with v_des = v_{k+1|k} */

    /* 3.-4. intention and variable damping (Table 2.1, Table 2.2, 2.35) */
    double K_HIG = intention(p, v_hat, dF_h);
    double F_prev = s->F_cmd_prev;
    double K_RRG = robot_reaction_gain(K_HIG, v_hat, F_prev, p->K_RRG_low, p->K_RRG_high);
    double b;
    if (p->variable_impedance) {
        b = p->b0 + K_HIG * K_RRG;
        double lo = p->b_min, hi = p->b_max;
        b = lo > b ? lo : b;
        b = hi < b ? hi : b;
    } else {
        b = p->b0;
    }

    /* 5. impedance law (2.32)-(2.34): incremental PI state plus b_k v_k */
    double F_pi = s->F_pi = s->F_pi + (c->A_pi * e + c->B_pi * s->e_prev);
    s->e_prev = e;
    double F_cmd = F_pi + b * v_meas;

    /* 6. internal force controller (2.41)-(2.45), sign chosen to cancel the conflict */
    double F_int = F_h_hat * F_r_meas <= 0.0 ? -F_r_meas : 0.0; /* (2.41) */
    if (F_int != 0.0 || !p->ifc_reset) /* (2.42): trapezoidal integral of F_int */
        s->ifc_integral = s->ifc_integral + 0.5 * Ts * (F_int + s->F_int_prev);
    else /* ifc_reset: the conflict has ended, its integral restarts */
        s->ifc_integral = 0.0;
    s->F_int_prev = F_int;
    double F_ifc = p->kp_ifc * F_int + p->ki_ifc * s->ifc_integral;
    if (p->internal_force_control)
        F_cmd = F_cmd + F_ifc;

    /* 7. safety: rate limit, then saturation */
    double max_change = p->dF_max * Ts;
    double lo = F_prev - max_change, hi = F_prev + max_change;
    F_cmd = lo > F_cmd ? lo : F_cmd;
    F_cmd = hi < F_cmd ? hi : F_cmd;
    lo = -p->F_max;
    hi = p->F_max;
    F_cmd = lo > F_cmd ? lo : F_cmd;
    F_cmd = hi < F_cmd ? hi : F_cmd;
    s->F_cmd_prev = F_cmd;
    s->k++;
    double out[PHRC_N_OUTPUTS] = {F_cmd, F_h_hat, dF_h, K_HIG, K_RRG, b, F_int, F_ifc};
    memcpy(s->last, out, sizeof out);
    return 0;
}
