"""Controller core against hand-computed values and independent implementations.

Layers: the pure-Python Riccati iteration against scipy's DARE
solver plus a numpy solution of the unobservable position's cross-covariance;
the fuzzy estimator against Table 2.1 typed in from the thesis (docs/thesis-reading.md's
reading of the lost cells) and a separate reference implementation here; the
robot reaction gain against the eight rows of Table 2.2; the impedance law and
the IFC against recurrences written out by hand; the run state against
bit-identical replays.
"""

import json
import math
from itertools import product

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st

from controller_fmu.core import (
    RULES,
    ControllerInputError,
    ControllerParams,
    HapticController,
    IntentionEstimator,
    KalmanObserver,
    discrete_model,
    memberships,
    robot_reaction_gain,
    steady_state_gain,
)

# ---------------------------------------------------------------------------
# Kalman observer (2.7)-(2.22)
# ---------------------------------------------------------------------------


def independent_gain(M, Ts, R_v, R_w, W_x=0.0, W_v=0.0):
    """Steady-state gain [K_x, K_v, K_F] computed without the code under test.

    Only the velocity is measured, so x is unobservable and the 3-state DARE has
    no stabilising solution. The position never feeds back into [v, F_h]
    (first column of A is e_1), so:

    * [v, F_h] is an observable 2-state system: scipy's DARE gives its prior
      covariance P2, hence S = P2_vv + R_v, K_v and K_F;
    * the prior cross-covariance c = [P_xv, P_xF] satisfies the linear
      fixed-point equation (from (2.19) and (2.21) with C in place of A)
          c = (c (I - K2 C2)^T + a12 P2_post) A2^T + R_w W_x [W_v, 1],
      with a12 = [Ts, Ts^2/(2M)] the position row of A over (v, F_h); solved
      with numpy, K_x = P_xv / S.
    """
    b_x, b_v = Ts * Ts / (2.0 * M), Ts / M
    A2 = np.array([[1.0, b_v], [0.0, 1.0]])
    C2 = np.array([[1.0, 0.0]])
    w2 = np.array([[W_v], [1.0]])
    Q2 = R_w * (w2 @ w2.T)
    P2 = scipy.linalg.solve_discrete_are(A2.T, C2.T, Q2, np.array([[R_v]]))
    S = P2[0, 0] + R_v
    K2 = P2 @ C2.T / S
    P2_post = (np.eye(2) - K2 @ C2) @ P2
    a12 = np.array([[Ts, b_x]])
    q = R_w * W_x * w2.T
    lhs = np.eye(2) - A2 @ (np.eye(2) - K2 @ C2)
    c = np.linalg.solve(lhs, (a12 @ P2_post @ A2.T + q).T)
    return np.array([c[0, 0] / S, K2[0, 0], K2[1, 0]]), P2


GAIN_CASES = [
    # (M, Ts, R_v, R_w, W_x, W_v)
    (44.0, 0.01, 2.5e-5, 1.0, 0.0, 0.0),  # the defaults
    (44.0, 0.01, 1e-3, 0.1, 0.0, 0.0),  # the thesis's "R_v = 1 mm", R_w/R_v = 100
    (44.0, 0.01, 2.5e-5, 1.0, 1e-3, 1e-2),  # state noise also on x and v (W_d != 0)
    (10.0, 0.005, 1e-4, 3.0, 1e-5, 2e-3),
    (200.0, 0.02, 1e-6, 50.0, 0.0, 0.0),
    (2.0, 0.001, 1e-2, 1e-3, 0.0, 0.0),  # slow convergence (thousands of iterations)
]


@pytest.mark.parametrize("M, Ts, R_v, R_w, W_x, W_v", GAIN_CASES)
def test_steady_state_gain_matches_scipy_dare(M, Ts, R_v, R_w, W_x, W_v):
    obs = KalmanObserver(M, Ts, R_v, R_w, W_x, W_v)
    K_ref, P2_ref = independent_gain(M, Ts, R_v, R_w, W_x, W_v)
    np.testing.assert_allclose(obs.K, K_ref, rtol=1e-9, atol=0.0)
    # the observable block of the prior covariance is the DARE solution
    P_prior = np.array(obs.P_prior)
    np.testing.assert_allclose(P_prior[1:, 1:], P2_ref, rtol=1e-9, atol=0.0)


def _matmul_by_index(a, b):
    """The product the C twins compute: index by index, each element a running sum from
    0.0 in index order k."""
    out = [[0.0] * len(b[0]) for _ in a]
    for i in range(len(a)):
        for j in range(len(b[0])):
            for k in range(len(b)):
                out[i][j] += a[i][k] * b[k][j]
    return out


def test_matmul_is_bit_for_bit_the_index_by_index_sum():
    """The product adds the same products in the same order as the C twins, including
    signed zeros, infinities and NaN."""
    import random
    import struct

    from controller_fmu.core import linalg

    rng = random.Random(30)
    specials = [0.0, -0.0, math.inf, -math.inf, math.nan, 5e-324, 1e308]

    def value():
        return rng.choice(specials) if rng.random() < 0.1 else rng.uniform(-1e3, 1e3) * \
            10.0 ** rng.randint(-12, 12)
    for _ in range(400):
        r, k, c = rng.randint(1, 4), rng.randint(1, 4), rng.randint(1, 4)
        a = [[value() for _ in range(k)] for _ in range(r)]
        b = [[value() for _ in range(c)] for _ in range(k)]
        got, ref = linalg.matmul(a, b), _matmul_by_index(a, b)
        assert [[struct.pack("<d", x) for x in row] for row in got] == \
            [[struct.pack("<d", x) for x in row] for row in ref]
    with pytest.raises(ValueError, match="matmul"):
        linalg.matmul([[1.0, 2.0]], [[1.0], [2.0], [3.0]])


def test_matmul_rounds_as_a_plain_running_sum_under_every_interpreter():
    """1 + 1e100 + 1 - 1e100: a running sum loses both ones (0.0); a compensated sum (CPython
    3.12's sum()) keeps them (2.0), and the gains would then depend on the interpreter."""
    from controller_fmu.core import linalg

    assert linalg.matmul([[1.0, 1e100, 1.0, -1e100]], [[1.0]] * 4) == [[0.0]]


@pytest.mark.parametrize("M, Ts, R_v, R_w, W_x, W_v", GAIN_CASES[:5])
def test_steady_state_gain_is_the_index_by_index_iterations(monkeypatch, M, Ts, R_v, R_w,
                                                            W_x, W_v):
    """The Riccati iteration with the map-based product gives the gain, covariances and
    iteration count of the index-by-index one, to the last bit."""
    from controller_fmu.core import observer

    A, _, C, W = discrete_model(M, Ts, W_x, W_v)
    Wt = [list(r) for r in zip(*W, strict=True)]
    Q = [[x * R_w for x in row] for row in _matmul_by_index(W, Wt)]
    fast = steady_state_gain(A, C, Q, R_v)
    monkeypatch.setattr(observer, "matmul", _matmul_by_index)
    assert steady_state_gain(A, C, Q, R_v) == fast


def test_gain_uses_measurement_matrix_not_state_matrix():
    """(2.20)-(2.21) print A where C belongs; with A the 'gain' would be 3x3."""
    A, _, C, W = discrete_model(44.0, 0.01)
    Q = (np.array(W) @ np.array(W).T).tolist()
    gain, P_prior, _, _ = steady_state_gain(A, C, Q, 2.5e-5)
    assert len(gain) == 3
    S = P_prior[1][1] + 2.5e-5  # C P C^T + R_v with C = [0 1 0]
    assert gain == pytest.approx([P_prior[0][1] / S, P_prior[1][1] / S, P_prior[2][1] / S],
                                 rel=1e-12)
    # the velocity gain is P_vv/(P_vv + R_v): strictly between 0 and 1
    assert 0.0 < gain[1] < 1.0


def test_discrete_model_is_exact_zoh_and_matches_2_13_2_14():
    M, Ts = 44.0, 0.01
    A, B, C, W = discrete_model(M, Ts)
    # independent: matrix exponential of the augmented continuous model (2.2)-(2.3)
    Ac = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0 / M], [0.0, 0.0, 0.0]])
    Phi = scipy.linalg.expm(Ac * Ts)
    np.testing.assert_allclose(np.array(A)[:2, :2], Phi[:2, :2], rtol=0, atol=1e-15)
    Bd = Phi[:2, 2]
    np.testing.assert_allclose([B[0][0], B[1][0]], Bd, rtol=1e-12)
    np.testing.assert_allclose(np.array(A)[:2, 2], Bd, rtol=1e-12)  # (2.11): [A_d B_d]
    # (2.13): A_d = [1 0.01; 0 1]
    assert np.array(A)[:2, :2].tolist() == [[1.0, 0.01], [0.0, 1.0]]
    # (2.14): B_d = 1e-3 [0.0011 0.2273]^T to the printed digits
    assert round(B[0][0] * 1e3, 4) == 0.0011
    assert round(B[1][0] * 1e3, 4) == 0.2273
    assert B[2][0] == 0.0  # (2.11): [B_d; 0]
    assert C == [[0.0, 1.0, 0.0]]  # (2.12), (2.15)
    assert [w[0] for w in W] == [0.0, 0.0, 1.0]  # (2.11) with W_d = 0


def test_observer_update_is_the_one_step_form_2_22():
    """X_k|k = (I - K C) A X + (I - K C) B F^r + K y, eq (2.22), computed with numpy."""
    obs = KalmanObserver(44.0, 0.01, 2.5e-5, 1.0)
    A, B, C = np.array(obs.A), np.array(obs.B), np.array(obs.C)
    K = np.array(obs.K).reshape(3, 1)
    K1 = (np.eye(3) - K @ C) @ A
    K2 = (np.eye(3) - K @ C) @ B
    X = np.array([0.1, -0.2, 5.0])
    obs.x_post = X.tolist()
    for y, u in [(0.05, 3.0), (-0.1, -20.0), (0.3, 0.0), (0.0, 7.5)]:
        X = K1 @ X + K2[:, 0] * u + K[:, 0] * y
        np.testing.assert_allclose(obs.update(y, u), X, rtol=1e-12, atol=1e-12)


@settings(max_examples=30, deadline=None)
@given(F_h=st.floats(-300.0, 300.0), F_r0=st.floats(-100.0, 100.0),
       F_r_amp=st.floats(0.0, 50.0), v0=st.floats(-1.0, 1.0))
def test_observer_force_estimate_converges_to_constant_force(F_h, F_r0, F_r_amp, v0):
    """A mass under a constant unknown F_h and a known, varying F_r: F_h_est -> F_h."""
    M, Ts = 44.0, 0.01
    obs = _DEFAULT_OBSERVER
    obs.reset(v0=0.0)  # the observer knows neither the force nor the initial velocity
    v = v0
    F_r_prev = 0.0
    for k in range(300):
        F_r = F_r0 + F_r_amp * math.sin(0.37 * k)
        _, _, F_h_est = obs.update(v, F_r_prev)
        v += (F_h + F_r) * Ts / M  # exact ZOH step of the true mass
        F_r_prev = F_r
    assert F_h_est == pytest.approx(F_h, abs=1e-6 * max(1.0, abs(F_h) + abs(v0) * M / Ts))


_DEFAULT_OBSERVER = KalmanObserver(44.0, 0.01, 2.5e-5, 1.0)


# ---------------------------------------------------------------------------
# Table 2.1: the Takagi-Sugeno intention estimator
# ---------------------------------------------------------------------------

# Table 2.1 as docs/thesis-reading.md reads it: rows dF_h (P, Z, N), columns v (P, Z, N)
TABLE_2_1 = {("P", "P"): 1.0, ("P", "Z"): 0.5, ("P", "N"): -1.0,
             ("Z", "P"): 0.0, ("Z", "Z"): 0.0, ("Z", "N"): 0.0,
             ("N", "P"): -1.0, ("N", "Z"): -0.5, ("N", "N"): 1.0}
PURE = {"P": 1.0, "Z": 0.0, "N": -1.0}


def reference_k_hig(v, dF, v_scale, dF_scale):
    """Independent reference: triangles, product inference, weighted average."""
    def tri(z, s):
        r = max(-1.0, min(1.0, z / s))
        return {"P": max(r, 0.0), "Z": 1.0 - abs(r), "N": max(-r, 0.0)}

    mu_dF, mu_v = tri(dF, dF_scale), tri(v, v_scale)
    num = sum(mu_dF[a] * mu_v[b] * TABLE_2_1[a, b] for a, b in TABLE_2_1)
    den = sum(mu_dF[a] * mu_v[b] for a, b in TABLE_2_1)
    return num / den


def test_rules_are_table_2_1():
    labels = ("P", "Z", "N")
    for i, j in product(range(3), range(3)):
        assert RULES[i][j] == TABLE_2_1[labels[i], labels[j]]
    # the five output singletons of the text, {-1, -0.5, 0, 0.5, 1} (printed "-1" twice)
    assert sorted({r for row in RULES for r in row}) == [-1.0, -0.5, 0.0, 0.5, 1.0]


@pytest.mark.parametrize("dF_label, v_label", list(product("PZN", "PZN")))
@pytest.mark.parametrize("overdrive", [1.0, 3.0])
def test_k_hig_table_2_1_pure_inputs(dF_label, v_label, overdrive):
    v_scale, dF_scale = 0.2, 100.0
    est = IntentionEstimator(v_scale, dF_scale)
    v = overdrive * PURE[v_label] * v_scale
    dF = overdrive * PURE[dF_label] * dF_scale
    assert est(v, dF) == TABLE_2_1[dF_label, v_label]


@pytest.mark.parametrize("v_frac, dF_frac, expected", [
    # hand-computed bilinear blends of neighbouring singletons
    (0.5, 1.0, 0.5 * 1.0 + 0.5 * 0.5),  # v half-way P/Z, dF fully P
    (-0.5, 1.0, 0.5 * -1.0 + 0.5 * 0.5),  # v half-way Z/N, dF fully P
    (1.0, 0.5, 0.5 * 1.0 + 0.5 * 0.0),  # dF half-way P/Z, v fully P
    (0.25, -0.5, 0.5 * (0.25 * -1.0 + 0.75 * -0.5)),  # = -0.3125
    (-0.25, -0.5, 0.5 * (0.25 * 1.0 + 0.75 * -0.5)),  # = -0.0625
    (0.0, 0.0, 0.0),
])
def test_k_hig_between_pure_inputs_hand_values(v_frac, dF_frac, expected):
    est = IntentionEstimator(0.2, 100.0)
    assert est(v_frac * 0.2, dF_frac * 100.0) == pytest.approx(expected, abs=1e-15)


@settings(max_examples=200, deadline=None)
@given(v=st.floats(-1.0, 1.0), dF=st.floats(-500.0, 500.0),
       dv=st.floats(-1e-3, 1e-3), ddF=st.floats(-1.0, 1.0),
       v_scale=st.floats(0.01, 2.0), dF_scale=st.floats(1.0, 1000.0))
def test_k_hig_is_lipschitz_continuous(v, dF, dv, ddF, v_scale, dF_scale):
    """Small input changes give small output changes.

    Bilinear interpolation of Table 2.1: the largest jump between neighbouring
    singletons is 1.5 along v (0.5 -> -1) and 1 along dF, so
    |dK| <= 1.5 |dv| / v_scale + |ddF| / dF_scale. A crisp (rule-switching)
    estimator would break this by a jump of up to 2.
    """
    est = IntentionEstimator(v_scale, dF_scale)
    k1 = est(v, dF)
    k2 = est(v + dv, dF + ddF)
    assert abs(k2 - k1) <= 1.5 * abs(dv) / v_scale + abs(ddF) / dF_scale + 1e-12
    assert k1 == pytest.approx(reference_k_hig(v, dF, v_scale, dF_scale), abs=1e-12)


finite = st.floats(allow_nan=False, allow_infinity=False)


@settings(max_examples=300, deadline=None)
@given(v=finite, dF=finite, v_scale=st.floats(1e-9, 1e9), dF_scale=st.floats(1e-9, 1e9))
def test_k_hig_in_unit_interval_for_any_finite_input(v, dF, v_scale, dF_scale):
    k = IntentionEstimator(v_scale, dF_scale)(v, dF)
    assert -1.0 <= k <= 1.0


@pytest.mark.parametrize("dF", [-150.0, -20.0, 0.0, 35.0, 100.0])
def test_k_hig_nan_input_counts_as_no_evidence(dF):
    """A NaN input is 'zero' (no evidence either way), never a NaN gain."""
    est = IntentionEstimator(0.2, 100.0)
    assert est(math.nan, dF) == est(0.0, dF)
    assert est(0.1, math.nan) == est(0.1, 0.0) == 0.0
    assert memberships(math.nan, 1.0) == (0.0, 1.0, 0.0)


def test_k_hig_infinite_input_saturates():
    est = IntentionEstimator(0.2, 100.0)
    assert est(math.inf, math.inf) == 1.0
    assert est(-math.inf, math.inf) == -1.0
    assert est(0.0, -math.inf) == -0.5


# ---------------------------------------------------------------------------
# Table 2.2: robot reaction gain
# ---------------------------------------------------------------------------

# (intention, sign v_k, sign F^r_{k-1}) -> Low/High: Table 2.2 with its minus signs
# restored (docs/thesis-reading.md): Low when the robot's last force already agrees with the
# intention (accelerate: same sign as v; decelerate: opposite sign).
TABLE_2_2 = [
    ("acc", +1, +1, "low"),
    ("acc", +1, -1, "high"),
    ("acc", -1, +1, "high"),
    ("acc", -1, -1, "low"),
    ("dec", +1, +1, "high"),
    ("dec", +1, -1, "low"),
    ("dec", -1, +1, "low"),
    ("dec", -1, -1, "high"),
]


@pytest.mark.parametrize("intention, sv, sf, level", TABLE_2_2)
@pytest.mark.parametrize("k_mag, v_mag, f_mag", [(1.0, 0.3, 25.0), (0.01, 1e-4, 0.5)])
def test_k_rrg_table_2_2(intention, sv, sf, level, k_mag, v_mag, f_mag):
    K_HIG = k_mag if intention == "acc" else -k_mag
    low, high = 10.0, 40.0
    got = robot_reaction_gain(K_HIG, sv * v_mag, sf * f_mag, low, high)
    assert got == (low if level == "low" else high)


@pytest.mark.parametrize("K_HIG, v, F", [(0.0, 0.3, -25.0), (0.7, 0.0, -25.0),
                                         (-0.7, 0.3, 0.0)])
def test_k_rrg_low_when_nothing_to_correct(K_HIG, v, F):
    assert robot_reaction_gain(K_HIG, v, F, 10.0, 40.0) == 10.0


# ---------------------------------------------------------------------------
# HapticController: impedance law, VIC wiring, IFC, safety, run state
# ---------------------------------------------------------------------------

WIDE = {"F_max": 1e9, "dF_max": 1e12}  # take the safety limits out of the way


def input_sequence(n, seed=1):
    """A deterministic, sign-changing input sequence (v_meas, F_r_meas)."""
    rows = []
    for k in range(n):
        t = 0.01 * k
        v = 0.4 * math.sin(1.3 * t) + 0.05 * math.sin(17.0 * t + seed)
        F = 30.0 * math.sin(0.9 * t + 0.5 * seed) + 4.0 * math.cos(11.0 * t)
        rows.append((v, F))
    return rows


def test_damping_term_is_added_once_not_integrated():
    """(2.32): F = Kp e + Ki int e + b v. With Kp = Ki = 0 the command is exactly b0 v_k.

    The literal (2.34) F_k = F_{k-1} + ... + b v_k would instead accumulate b v.
    """
    ctrl = HapticController(ControllerParams(Kp=0.0, Ki=0.0, b0=20.0, **WIDE))
    for v, F in input_sequence(200):
        out = ctrl.step(v, F)
        assert out.F_r_cmd == pytest.approx(20.0 * v, rel=1e-12, abs=1e-15)
        assert out.b == 20.0


@pytest.mark.parametrize("Kp, Ki", [(1000.0, 0.0), (0.0, 500.0), (800.0, 300.0)])
def test_pi_part_is_tustin_of_2_32_with_predicted_velocity_error(Kp, Ki):
    """F_cmd,k = Kp e_k + Ki * trapezoid(e) with e_k = v_{k+1|k} - v_k, (2.23), (2.30)-(2.33)."""
    p = ControllerParams(Kp=Kp, Ki=Ki, b0=0.0, **WIDE)
    ctrl = HapticController(p)
    Ts, M = p.Ts, p.M
    errors = []
    for v, F in input_sequence(300):
        out = ctrl.step(v, F)
        v_hat = ctrl.observer.x_post[1]
        v_next = v_hat + Ts / M * (F + out.F_h_est)  # (2.23), velocity row
        e = v_next - v
        expected = Kp * e + Ki * Ts * (sum(errors) + 0.5 * e)
        errors.append(e)
        assert out.F_r_cmd == pytest.approx(expected, rel=1e-9, abs=1e-9)


def test_vic_wiring_b_k_2_35_and_force_rate_filter():
    p = ControllerParams(variable_impedance=True, **WIDE)
    ctrl = HapticController(p)
    alpha = 1.0 - math.exp(-p.Ts / p.tau_dF)
    dF, F_h_prev = 0.0, None
    F_cmd_prev = 0.0  # Table 2.2's F^r_{k-1}: the controller's own previous command
    seen_high = seen_low = False
    for v, F in input_sequence(600, seed=3):
        out = ctrl.step(v, F)
        v_hat = ctrl.observer.x_post[1]
        rate = 0.0 if F_h_prev is None else (out.F_h_est - F_h_prev) / p.Ts
        dF += alpha * (rate - dF)
        F_h_prev = out.F_h_est
        assert out.dF_h_est == pytest.approx(dF, rel=1e-9, abs=1e-9)
        k_hig = reference_k_hig(v_hat, out.dF_h_est, p.v_scale, p.dF_scale)
        assert k_hig == pytest.approx(out.K_HIG, abs=1e-12)
        agreement = v_hat * F_cmd_prev
        disagrees = (k_hig > 0 and agreement < 0) or (k_hig < 0 and agreement > 0)
        k_rrg = p.K_RRG_high if disagrees else p.K_RRG_low
        assert k_rrg == out.K_RRG
        F_cmd_prev = out.F_r_cmd
        seen_high |= disagrees
        seen_low |= not disagrees
        b = min(max(p.b0 + out.K_HIG * out.K_RRG, p.b_min), p.b_max)  # (2.35), bounded
        assert out.b == pytest.approx(b, abs=1e-12)
    assert seen_high and seen_low  # the sequence exercised both rows kinds


def test_sic_keeps_constant_damping():
    ctrl = HapticController(ControllerParams(variable_impedance=False))
    p = ctrl.params
    assert all(ctrl.step(v, F).b == p.b0 for v, F in input_sequence(200))


def conflict_inputs(F_h, F_r, n, v0=0.0, M=44.0, Ts=0.01):
    """Velocities of a free mass pushed by F_h + F_r, with the wrist reading F_r."""
    v, rows = v0, []
    for _ in range(n):
        rows.append((v, F_r))
        v += (F_h + F_r) * Ts / M
    return rows


@pytest.mark.parametrize("F_h, F_r", [(60.0, -20.0), (-60.0, 20.0)])
def test_ifc_pushes_conflicting_force_toward_zero(F_h, F_r):
    """(2.41)-(2.45) with the sign chosen to cancel the conflict (docs/thesis-reading.md).

    The human pushes one way, the robot's measured force the other: the IFC term
    has the sign opposite to the robot's force, so the command with IFC is
    shifted from the IFC-off command towards cancelling the robot's conflicting
    force; with ki = 0 the shift is exactly kp |F_r|.
    """
    kp = 0.5
    base = {"kp_ifc": kp, "ki_ifc": 0.0, **WIDE}
    on = HapticController(ControllerParams(internal_force_control=True, **base))
    off = HapticController(ControllerParams(internal_force_control=False, **base))
    for k, (v, Fr) in enumerate(conflict_inputs(F_h, F_r, 300)):
        a, b = on.step(v, Fr), off.step(v, Fr)
        if k < 100:
            continue  # let the observer find F_h
        assert a.F_h_est == pytest.approx(F_h, rel=1e-3)
        assert a.F_int_est == -Fr  # (2.41): the robot is the one responsible
        assert a.F_ifc == pytest.approx(-kp * Fr, rel=1e-12)
        assert a.F_ifc * Fr < 0.0  # opposes the robot's conflicting force
        assert a.F_r_cmd - b.F_r_cmd == pytest.approx(a.F_ifc, rel=1e-9)
        assert b.F_ifc == a.F_ifc and b.F_r_cmd != a.F_r_cmd  # diagnosed, not applied


def test_ifc_integral_ramps_at_ki_times_conflict_and_restarts():
    ki = 2.0
    p = ControllerParams(internal_force_control=True, kp_ifc=0.0, ki_ifc=ki, **WIDE)
    ctrl = HapticController(p)
    outs = [ctrl.step(v, F) for v, F in conflict_inputs(60.0, -20.0, 300)]
    # steady conflict F_int = 20 N: F_IFC grows by ki * 20 N * Ts per step
    for k in range(150, 299):
        assert outs[k + 1].F_ifc - outs[k].F_ifc == pytest.approx(ki * 20.0 * p.Ts, rel=1e-9)
    assert outs[-1].F_ifc > 0.0
    # then agreement (the robot pushes along with the human): no internal force, and
    # the integral restarts instead of carrying the old conflict
    v_end = 40.0 * 300 * p.Ts / p.M
    for v, F in conflict_inputs(60.0, 15.0, 200, v0=v_end):
        out = ctrl.step(v, F)
    assert out.F_h_est == pytest.approx(60.0, rel=1e-3)
    assert out.F_int_est == 0.0 and out.F_ifc == 0.0
    assert ctrl.get_state()["ifc_integral"] == 0.0


def test_ifc_without_reset_holds_its_integral_through_agreement():
    """ifc_reset = False: the trapezoidal integral of F_int runs on, F_int = 0 adds nothing
    after the half step at the transition, so F_IFC stays at ki * (the conflict's integral)."""
    ki = 2.0
    p = ControllerParams(internal_force_control=True, kp_ifc=0.0, ki_ifc=ki, ifc_reset=False,
                         **WIDE)
    ctrl = HapticController(p)
    outs = [ctrl.step(v, F) for v, F in conflict_inputs(60.0, -20.0, 300)]
    held = ctrl.get_state()["ifc_integral"]
    last_conflict = outs[-1].F_int_est
    v_end = 40.0 * 300 * p.Ts / p.M
    agreed = [ctrl.step(v, F) for v, F in conflict_inputs(60.0, 15.0, 200, v0=v_end)]
    assert all(o.F_int_est == 0.0 for o in agreed[50:])
    expected = held + 0.5 * p.Ts * last_conflict  # the one trapezoid half step
    assert ctrl.get_state()["ifc_integral"] == pytest.approx(expected, rel=1e-12)
    assert agreed[-1].F_ifc == pytest.approx(ki * expected, rel=1e-12) and expected > 1.0


def test_no_conflict_means_no_ifc():
    on = HapticController(ControllerParams(internal_force_control=True, **WIDE))
    off = HapticController(ControllerParams(internal_force_control=False, **WIDE))
    for k, (v, F) in enumerate(conflict_inputs(40.0, 20.0, 300)):
        a, b = on.step(v, F), off.step(v, F)
        if k >= 100:
            assert a.F_int_est == 0.0 and a.F_ifc == 0.0
            assert a.F_r_cmd == b.F_r_cmd


def test_safety_rate_limit_and_saturation():
    p = ControllerParams(variable_impedance=True, internal_force_control=True,
                         F_max=100.0, dF_max=1000.0)
    ctrl = HapticController(p)
    prev = 0.0
    step_limit = p.dF_max * p.Ts
    hit_rate = hit_max = False
    for k in range(400):
        v = 3.0 if (k // 50) % 2 == 0 else -3.0  # violent velocity reversals
        out = ctrl.step(v, 500.0 * math.sin(0.2 * k))
        assert abs(out.F_r_cmd) <= p.F_max
        assert abs(out.F_r_cmd - prev) <= step_limit * (1 + 1e-12)
        hit_rate |= abs(abs(out.F_r_cmd - prev) - step_limit) < 1e-9
        hit_max |= abs(out.F_r_cmd) == p.F_max
        assert p.b_min <= out.b <= p.b_max
        prev = out.F_r_cmd
    assert hit_rate and hit_max  # both limits were actually exercised


@settings(max_examples=25, deadline=None)
@given(st.lists(st.tuples(st.floats(-50.0, 50.0), st.floats(-5000.0, 5000.0)),
                min_size=1, max_size=40),
       st.booleans(), st.booleans())
def test_outputs_bounded_for_any_bounded_inputs(inputs, vic, ifc):
    p = ControllerParams(variable_impedance=vic, internal_force_control=ifc)
    ctrl = HapticController(p)
    for v, F in inputs:
        out = ctrl.step(v, F)
        assert -1.0 <= out.K_HIG <= 1.0
        assert p.b_min <= out.b <= p.b_max
        assert abs(out.F_r_cmd) <= p.F_max
        assert all(math.isfinite(x) for x in out)


@pytest.mark.parametrize("v, F, name", [(1.7e308, 0.0, "v_meas"), (0.0, 1.7e308, "F_r_meas"),
                                         (2e3, 0.0, "v_meas"), (0.0, -2e7, "F_r_meas")])
def test_out_of_range_inputs_are_refused_and_leave_the_state_intact(v, F, name):
    """Finite but absurd inputs would overflow the observer: refused, nothing changes."""
    ctrl = HapticController(ControllerParams())
    ctrl.step(0.1, 1.0)
    before = ctrl.get_state()
    with pytest.raises(ControllerInputError, match=rf"{name} must be finite and within"):
        ctrl.step(v, F)
    assert ctrl.get_state() == before
    assert math.isfinite(ctrl.step(0.0, 0.0).F_r_cmd)



VIC_IFC = {"variable_impedance": True, "internal_force_control": True}


def test_get_set_state_round_trip_is_bit_identical():
    p = ControllerParams(**VIC_IFC)
    seq = input_sequence(700, seed=5)
    a = HapticController(p)
    for v, F in seq[:400]:
        a.step(v, F)
    saved = json.loads(json.dumps(a.get_state()))  # survives a JSON round trip (FMU state)
    expected = [a.step(v, F) for v, F in seq[400:]]
    # a controller with a different history, then restored: must replay bit for bit
    b = HapticController(p)
    for v, F in input_sequence(123, seed=9):
        b.step(v, F)
    b.set_state(saved)
    got = [b.step(v, F) for v, F in seq[400:]]
    assert got == expected
    # and rolling the same controller back works too
    a.set_state(saved)
    assert [a.step(v, F) for v, F in seq[400:]] == expected


def test_set_state_restores_last_outputs():
    p = ControllerParams(**VIC_IFC)
    a = HapticController(p)
    for v, F in input_sequence(50):
        a.step(v, F)
    state = a.get_state()
    b = HapticController(p)
    b.set_state(state)
    assert b.last == a.last
    assert b.get_state() == state


def test_reset_restores_initial_behaviour():
    p = ControllerParams(**VIC_IFC)
    seq = input_sequence(300, seed=2)
    fresh = HapticController(p)
    expected = [fresh.step(v, F) for v, F in seq]
    used = HapticController(p)
    initial_state = used.get_state()
    for v, F in input_sequence(500, seed=7):
        used.step(v, F)
    assert used.get_state() != initial_state
    used.reset()
    assert used.get_state() == initial_state
    assert [used.step(v, F) for v, F in seq] == expected
