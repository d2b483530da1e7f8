"""Kalman observer of the table state and the human force, eqs (2.7)-(2.22).

State X = [x, v, F_h]. The human force is modelled as a random walk (2.8), so it
is estimated like a disturbance from the measured velocity and the measured
robot force. The gain is the steady-state (static) Kalman gain, obtained once at
construction by iterating the Riccati recursion (2.19)-(2.21) until the error
covariance converges, as the thesis does offline. For the default parameters the
iteration's result is shipped (``gains.py``, keyed by the iteration's input).

Misprint: (2.20) and (2.21) print the state matrix A where the measurement matrix
C belongs. We use the standard form K = P C^T (C P C^T + R_v)^-1 and
P = (I - K C) P (docs/thesis-reading.md).
"""

from .errors import ControllerParameterError
from .gains import GAINS
from .linalg import add, identity, matmul, scale, sub, transpose


def discrete_model(M, Ts, W_x=0.0, W_v=0.0):
    """Augmented discrete model (A, B, C, W) of (2.11)-(2.15).

    A_d, B_d are the exact zero-order-hold discretisation of the double
    integrator (2.2)-(2.3): for M = 44 kg and Ts = 10 ms, B_d = 1e-3 [0.0011, 0.2273]^T
    as printed in (2.14).
    """
    b_x = Ts * Ts / (2.0 * M)  # (2.14), position row
    b_v = Ts / M  # (2.14), velocity row
    A = [[1.0, Ts, b_x],  # (2.11): [A_d B_d; 0 1]
         [0.0, 1.0, b_v],
         [0.0, 0.0, 1.0]]
    B = [[b_x], [b_v], [0.0]]  # (2.11): [B_d; 0]
    C = [[0.0, 1.0, 0.0]]  # (2.12): [C_d 0], only the velocity is measured
    W = [[W_x], [W_v], [1.0]]  # (2.11): [W_d; 1]
    return A, B, C, W


def steady_state_gain(A, C, Q, R, tol=1e-15, max_iter=20_000):
    """Iterate (2.19)-(2.21) until the Kalman gain converges.

    Only the velocity is measured, so the position is unobservable: its error
    variance P[0][0] grows by a constant every step and never converges. The
    gain does (the position row of K depends only on the converged cross
    covariance), so convergence is judged on K. Returns (K, P_prior, P_post,
    iterations); K is a column (list of n floats) for a scalar measurement
    (C is 1 x n).
    """
    n = len(A)
    eye = identity(n)
    P_post = identity(n)
    At = transpose(A)
    Ct = transpose(C)
    K_old = None
    for iteration in range(1, max_iter + 1):
        P_prior = add(matmul(matmul(A, P_post), At), Q)  # (2.19)
        S = matmul(matmul(C, P_prior), Ct)[0][0] + R  # innovation variance
        K = [row[0] / S for row in matmul(P_prior, Ct)]  # (2.20), C for A
        KC = [[k * c for c in C[0]] for k in K]
        P_post = matmul(sub(eye, KC), P_prior)  # (2.21), C for A
        if K_old is not None and all(abs(a - b) <= tol * max(abs(a), abs(b), 1e-300)
                                     for a, b in zip(K, K_old, strict=True)):
            return K, P_prior, P_post, iteration
        K_old = K
    raise RuntimeError(f"Riccati iteration did not converge in {max_iter} iterations")


def model_inputs(M, Ts, R_v, R_w, W_x=0.0, W_v=0.0):
    """(A, C, Q, R) of the Riccati iteration for these parameters: (2.11)-(2.12), and
    Q = W R_w W^T of (2.19)."""
    A, _, C, W = discrete_model(M, Ts, W_x, W_v)
    return A, C, scale(matmul(W, transpose(W)), R_w), R_v


def gain_key(A, C, Q, R):
    """The key of a gain: the iteration's whole input, as tuples."""
    return (tuple(map(tuple, A)), tuple(map(tuple, C)), tuple(map(tuple, Q)), R)


# Steady-state gains already computed, keyed by the model: building a controller (every
# FMU instantiation and reset, every batch run) then skips the Riccati iteration, which
# costs milliseconds. The values are the ones the iteration returns; those of the default
# parameters are shipped (GAINS), the others are computed once per process.
_GAIN_CACHE = dict(GAINS)
_GAIN_CACHE_SIZE = 256


def _cached_gain(A, C, Q, R):
    key = gain_key(A, C, Q, R)
    hit = _GAIN_CACHE.get(key)
    if hit is None:
        K, P_prior, P_post, iterations = steady_state_gain(A, C, Q, R)
        hit = (tuple(K), tuple(map(tuple, P_prior)), tuple(map(tuple, P_post)), iterations)
        if len(_GAIN_CACHE) >= _GAIN_CACHE_SIZE:
            _GAIN_CACHE.clear()
            _GAIN_CACHE.update(GAINS)
        _GAIN_CACHE[key] = hit
    K, P_prior, P_post, iterations = hit
    return list(K), [list(r) for r in P_prior], [list(r) for r in P_post], iterations


class KalmanObserver:
    """Steady-state Kalman observer of [x, v, F_h], eq (2.22).

    Attributes after each ``update`` (filterpy style): ``x_prior`` (X_k|k-1),
    ``x_post`` (X_k|k), ``innovation`` (y_k - y_k|k-1).
    """

    def __init__(self, M, Ts, R_v, R_w, W_x=0.0, W_v=0.0):
        self.A, self.B, self.C, self.W = discrete_model(M, Ts, W_x, W_v)
        _, _, Q, _ = model_inputs(M, Ts, R_v, R_w, W_x, W_v)  # W R_w W^T in (2.19)
        try:
            self.K, self.P_prior, self.P_post, self.iterations = _cached_gain(
                self.A, self.C, Q, R_v)
        except RuntimeError as exc:
            raise ControllerParameterError(
                f"observer gain for R_v={R_v!r}, R_w={R_w!r}, Ts={Ts!r}: {exc}; the observer "
                "would be far too slow to follow a human force: raise R_w or lower R_v "
                "(docs/parameters.md, Observer speed)") from None
        self.reset()

    def reset(self, x0=0.0, v0=0.0, F_h0=0.0):
        self.x_post = [float(x0), float(v0), float(F_h0)]
        self.x_prior = list(self.x_post)
        self.innovation = 0.0

    def update(self, y, u_prev):
        """One observer step: y = measured velocity, u_prev = robot force over the last step.

        Written out element by element, each row summed as 0.0 + a0 x0 + a1 x1 + a2 x2 (the
        order of Python's ``sum`` over the row), which the native twin repeats bit for bit.
        """
        (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = self.A
        (b0,), (b1,), (b2,) = self.B
        k0, k1, k2 = self.K
        x0, x1, x2 = self.x_post
        # (2.16): prior from the model and the robot force applied over the last step
        p0 = (0.0 + a00 * x0 + a01 * x1 + a02 * x2) + b0 * u_prev
        p1 = (0.0 + a10 * x0 + a11 * x1 + a12 * x2) + b1 * u_prev
        p2 = (0.0 + a20 * x0 + a21 * x1 + a22 * x2) + b2 * u_prev
        self.x_prior = [p0, p1, p2]
        # (2.17): predicted measurement, the velocity
        innovation = self.innovation = y - p1
        # (2.18): correction with the static gain
        self.x_post = [p0 + k0 * innovation, p1 + k1 * innovation, p2 + k2 * innovation]
        return self.x_post
