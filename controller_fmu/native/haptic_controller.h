/* The haptic controller: the C twin of controller_fmu/core (observer.py, linalg.py,
 * fuzzy.py, controller.py, params.py). Same equations, same operation order: for
 * identical inputs its outputs equal the Python controller's bit for bit on IEEE-754
 * doubles (compile with -ffp-contract=off so no multiply-add is fused). The FMI layer
 * is fmi2_controller.c; constants and defaults come from the generated header
 * phri_controller_generated.h (orchestrator/fmukit/native_controller.py writes it from
 * the Python tables at build time).
 */
#ifndef PHRI_HAPTIC_CONTROLLER_H
#define PHRI_HAPTIC_CONTROLLER_H

#include <stddef.h>
#include <stdint.h>

#include "py_repr.h" /* Python's repr() of a float, for messages like the Python controller's */

/* the parameters, in controller_fmu.core.params.PARAMETERS order */
typedef struct {
    double Ts, M, R_v, R_w, W_x, W_v, Kp, Ki, b0;
    int variable_impedance, internal_force_control;
    double K_RRG_low, K_RRG_high, v_scale, dF_scale, tau_dF, kp_ifc, ki_ifc;
    int ifc_reset;
    double F_max, dF_max, b_min, b_max;
} phrc_params;

enum { PHRC_OUT_F_R_CMD, PHRC_OUT_F_H_EST, PHRC_OUT_DF_H_EST, PHRC_OUT_K_HIG,
       PHRC_OUT_K_RRG, PHRC_OUT_B, PHRC_OUT_F_INT_EST, PHRC_OUT_F_IFC, PHRC_N_OUTPUTS };

/* the run state (HapticController.get_state) */
typedef struct {
    double x_post[3];
    double F_h_prev, dF_h, e_prev, F_pi, F_int_prev, ifc_integral, F_cmd_prev;
    uint64_t k;
    double last[PHRC_N_OUTPUTS];
} phrc_state;

typedef struct {
    phrc_params p;
    /* observer.py: discrete model (2.11)-(2.15) and the steady-state gain */
    double A[3][3], B[3], K[3];
    long iterations;
    /* controller.py: constants of the definition */
    double A_pi, B_pi, bd_x, bd_v, alpha_dF;
    phrc_state s;
} phrc_controller;

/* ControllerParams.__post_init__ then HapticController.__init__ for the parameter
 * values in PARAMETERS order (Booleans as 0.0/1.0): 0, or -1 with the message of the
 * Python ControllerParameterError in err (-2: another exception, its message) */
int phrc_init(phrc_controller *c, const double values[], char *err, size_t err_size);
void phrc_reset(phrc_controller *c);
/* HapticController.step: 0, or -1 with the ControllerInputError message (nothing changed) */
int phrc_step(phrc_controller *c, double v_meas, double F_r_meas, char *err, size_t err_size);

#endif
