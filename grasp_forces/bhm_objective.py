"""Φ(P) = tr(W_p P + W_i P⁻¹) (eq. 17), its gradient and Hessian in u-coordinates.

Two evaluations of the same Φ on P = blockdiag(P_i(u_i), s_j) (:mod:`grasp_forces.bhm`):

* :class:`IsotropicObjective`, closed forms for weights whose diagonal blocks are
  multiples of the identity (the default W_p = W_i = I): from the eigenvalues of each
  block, tr P_i = n_b a and tr P_i⁻¹ = α/a + β a/q with q = a² − ‖v‖² — a few vector
  operations over all contacts at once, the hot path of ``"bhm-newton"``;
* :class:`MatrixObjective`, any symmetric positive-definite W_p, W_i: batched block
  inverses, ∇_P Φ = W_p − P⁻¹W_iP⁻¹ (eq. 19) pulled back by the u-basis.

Only the diagonal blocks of W_p and W_i enter Φ, because P is block diagonal. Both
return Φ, ∇_uΦ (k × 4) and the per-contact Hessian blocks (k × 4 × 4); a 1 × 1 f_max
block s = f_max − a/μ adds p_s s + w_s/s to the contact it limits.
"""

from __future__ import annotations

import math

import numpy as np

from grasp_forces._validate import finite_array
from grasp_forces.bhm import U_DIM, Structure, u_basis


def interior(struct: Structure, u: np.ndarray, f_max: np.ndarray):
    """(a, s, q, slack) when P(u) ≻ 0, else None: a > 0, q = a² − ‖v‖² > 0, f_max − f_n > 0.

    The eigenvalues of P_i are a and a ± ‖v‖ (notes §4), so these closed-form tests
    are the Cholesky test of every block.
    """
    a = u[:, 0]
    v = u[:, 1:]
    s = (v * v).sum(axis=1)
    q = a * a - s
    if not (a.min() > 0.0 and q.min() > 0.0):
        return None
    slack = f_max - a[struct.slack_contacts] / struct.mu_a[struct.slack_contacts]
    if slack.size and not slack.min() > 0.0:
        return None
    return a, s, q, slack


def _weight_matrix(value, n: int, name: str) -> np.ndarray:
    """W as an n × n symmetric positive-definite matrix (None → I, a positive scalar → c I)."""
    if value is None:
        return np.eye(n)
    W = finite_array(value, name)
    if W.ndim == 0:
        if not W > 0:
            raise ValueError(f"{name}: a scalar weight must be positive, got {float(W)!r}")
        return float(W) * np.eye(n)
    if W.shape != (n, n):
        raise ValueError(f"{name}: expected a scalar or an ({n}, {n}) matrix (n = size of P), got shape {W.shape}")
    if not np.allclose(W, W.T, rtol=0.0, atol=1e-12 * (1.0 + np.abs(W).max())):
        raise ValueError(f"{name}: must be symmetric")
    if np.linalg.eigvalsh(W).min() <= 0.0:
        raise ValueError(f"{name}: must be positive definite")
    return W


class Weights:
    """W_p and W_i (eq. 17) split into the diagonal blocks of P."""

    def __init__(self, struct: Structure, W_p=None, W_i=None):
        self.W_p = _weight_matrix(W_p, struct.n, "W_p")
        self.W_i = _weight_matrix(W_i, struct.n, "W_i")
        bounds = list(zip(struct.p_offsets[:-1], struct.p_offsets[1:]))
        self.p_blocks = [self.W_p[a:b, a:b] for a, b in bounds]
        self.i_blocks = [self.W_i[a:b, a:b] for a, b in bounds]
        self.isotropic = all(
            np.array_equal(B, B[0, 0] * np.eye(len(B))) for B in self.p_blocks + self.i_blocks
        )
        k = struct.k
        self.slack_p = np.array([B[0, 0] for B in self.p_blocks[k:]])
        self.slack_i = np.array([B[0, 0] for B in self.i_blocks[k:]])


class _Objective:
    """Shared parts: the f_max blocks and :meth:`value`.

    Subclasses give ``value_at(u, state)`` (Φ), ``change(u, state, new, new_state)``
    (Φ(new) − Φ(u)) and ``derivatives(u, state, hessian)`` (∇_uΦ and the Hessian blocks
    or None) at interior points with their :func:`interior` states. ``change`` is
    evaluated in difference form, without the cancellation of Φ(new) − Φ(u): near the
    optimum the decrease α‖D‖² falls below the round-off of Φ, and an Armijo test on
    plain differences then accepts steps at random — the limit cycle of notes §4.
    """

    def __init__(self, struct: Structure, weights: Weights, f_max: np.ndarray):
        self.struct = struct
        self.weights = weights
        self.f_max = f_max
        self.slack = struct.slack_contacts
        self.slack_mu = struct.mu_a[self.slack]

    def _slack_value(self, slack: np.ndarray) -> float:
        """p_s s + w_s/s of the f_max blocks (eq. 17 on a 1 × 1 block)."""
        w = self.weights
        return float((w.slack_p * slack + w.slack_i / slack).sum()) if slack.size else 0.0

    def _slack_change(self, slack: np.ndarray, new_slack: np.ndarray) -> float:
        """Change of p_s s + w_s/s in difference form: (p_s − w_s/(s s')) Δs."""
        if not slack.size:
            return 0.0
        w = self.weights
        return float(((w.slack_p - w.slack_i / (slack * new_slack)) * (new_slack - slack)).sum())

    def _add_slack_derivatives(self, slack: np.ndarray, g: np.ndarray, H: np.ndarray | None) -> None:
        """Chain rule through s = f_max − a/μ onto the a-coordinate of each limited contact."""
        if not slack.size:
            return
        w = self.weights
        g[self.slack, 0] -= (w.slack_p - w.slack_i / slack**2) / self.slack_mu
        if H is not None:
            H[self.slack, 0, 0] += 2.0 * w.slack_i / (slack**3 * self.slack_mu**2)

    def value(self, u: np.ndarray) -> float:
        """Φ(P(u)), or +inf when P(u) is not positive definite."""
        state = interior(self.struct, u, self.f_max)
        return math.inf if state is None else self.value_at(u, state)


class IsotropicObjective(_Objective):
    """Closed forms for W blocks p_b I, w_b I (module docstring)."""

    def __init__(self, struct: Structure, weights: Weights, f_max: np.ndarray):
        super().__init__(struct, weights, f_max)
        k = struct.k
        p = np.array([B[0, 0] for B in weights.p_blocks[:k]])
        w = np.array([B[0, 0] for B in weights.i_blocks[:k]])
        self.pn = p * struct.n_b
        self.wa = w * struct.alpha
        self.wb = w * struct.beta

    def value_at(self, u: np.ndarray, state) -> float:
        """Φ = Σ p n_b a + w(α/a + β a/q) (eq. 17 from the block eigenvalues)."""
        a, _, q, slack = state
        return float((self.pn * a + self.wa / a + self.wb * a / q).sum()) + self._slack_value(slack)

    def change(self, u: np.ndarray, state, new: np.ndarray, new_state) -> float:
        """Φ(new) − Φ(u) = Σ pΔa − wαΔa/(a a') + wβ(q Δa − a Δq)/(q q'), Δq = Δa(a + a') − Δs."""
        a, s, q, slack = state
        a2, s2, q2, slack2 = new_state
        da = a2 - a
        dv = new[:, 1:] - u[:, 1:]
        ds = (dv * (new[:, 1:] + u[:, 1:])).sum(axis=1)
        dq = da * (a + a2) - ds
        terms = self.pn * da - self.wa * da / (a * a2) + self.wb * (q * da - a * dq) / (q * q2)
        return float(terms.sum()) + self._slack_change(slack, slack2)

    def derivatives(self, u: np.ndarray, state, hessian: bool = True):
        """∂Φ/∂a = p n_b − wα/a² − wβ(a² + s)/q², ∂Φ/∂v = 2wβ a v/q²; Hessian blocks below.

        ∂²/∂a² = 2wα/a³ + 2wβ a(a² + 3s)/q³, ∂²/∂a∂v = −2wβ(3a² + s) v/q³,
        ∂²/∂v∂vᵀ = 2wβ a/q² I + 8wβ a v vᵀ/q³ (s = ‖v‖²).
        """
        a, s, q, slack = state
        v = u[:, 1:]
        iq = 1.0 / q
        wb_q2 = self.wb * iq * iq
        c1 = 2.0 * a * wb_q2
        g = np.empty((self.struct.k, U_DIM))
        g[:, 0] = self.pn - self.wa / (a * a) - wb_q2 * (a * a + s)
        g[:, 1:] = c1[:, None] * v
        H = None
        if hessian:
            wb_q3 = wb_q2 * iq
            H = (4.0 * c1 * iq)[:, None, None] * u[:, :, None] * u[:, None, :]
            H[:, 0, :] = (-2.0 * wb_q3 * (3.0 * a * a + s))[:, None] * u
            H[:, 1:, 0] = H[:, 0, 1:]
            H[:, 0, 0] = 2.0 * self.wa / (a * a * a) + 2.0 * wb_q3 * a * (a * a + 3.0 * s)
            H[:, _V_DIAG, _V_DIAG] += c1[:, None]
        self._add_slack_derivatives(slack, g, H)
        return g, H


_V_DIAG = np.arange(1, U_DIM)


class MatrixObjective(_Objective):
    """Any SPD W_p, W_i: per model group, batched P_i⁻¹ and the matrix gradient (eq. 19)."""

    def __init__(self, struct: Structure, weights: Weights, f_max: np.ndarray):
        super().__init__(struct, weights, f_max)
        self.groups = []
        for model, idx in struct.groups.items():
            F = u_basis(model)
            Wp = np.array([weights.p_blocks[i] for i in idx])
            Wi = np.array([weights.i_blocks[i] for i in idx])
            self.groups.append((idx, F, Wp, Wi))

    def value_at(self, u: np.ndarray, state) -> float:
        """Φ = Σ_i tr(W_p,i P_i) + tr(W_i,i P_i⁻¹) + f_max blocks (eq. 17)."""
        total = self._slack_value(state[3])
        for idx, F, Wp, Wi in self.groups:
            P = np.einsum("kj,jpq->kpq", u[idx], F)
            total += float((Wp * P).sum() + (Wi * np.linalg.inv(P)).sum())
        return total

    def change(self, u: np.ndarray, state, new: np.ndarray, new_state) -> float:
        """Φ(new) − Φ(u) = tr(W_p ΔP) − tr(W_i P'⁻¹ ΔP P⁻¹) (P'⁻¹ − P⁻¹ = −P'⁻¹ΔP P⁻¹)."""
        total = self._slack_change(state[3], new_state[3])
        for idx, F, Wp, Wi in self.groups:
            P = np.einsum("kj,jpq->kpq", u[idx], F)
            dP = np.einsum("kj,jpq->kpq", new[idx] - u[idx], F)
            total += float((Wp * dP).sum() - (Wi * (np.linalg.inv(P + dP) @ dP @ np.linalg.inv(P))).sum())
        return total

    def derivatives(self, u: np.ndarray, state, hessian: bool = True):
        """∂Φ/∂u_j = tr((W_p − Z) F_j), Z = P⁻¹W_iP⁻¹; ∂²Φ/∂u_j∂u_l = 2 tr(Z F_j P⁻¹ F_l)."""
        g = np.zeros((self.struct.k, U_DIM))
        H = np.zeros((self.struct.k, U_DIM, U_DIM)) if hessian else None
        for idx, F, Wp, Wi in self.groups:
            P = np.einsum("kj,jpq->kpq", u[idx], F)
            B = np.linalg.inv(P)
            Z = B @ Wi @ B
            g[idx] = np.einsum("kpq,jpq->kj", Wp - Z, F)
            if hessian:
                H[idx] = 2.0 * np.einsum("kpq,jqr,krs,lsp->kjl", Z, F, B, F, optimize=True)
        self._add_slack_derivatives(state[3], g, H)
        return g, H


def objective(struct: Structure, weights: Weights, f_max: np.ndarray) -> _Objective:
    """The fastest evaluation valid for these weights."""
    cls = IsotropicObjective if weights.isotropic else MatrixObjective
    return cls(struct, weights, f_max)


def p_gradient(struct: Structure, weights: Weights, x: np.ndarray, f_max: np.ndarray) -> np.ndarray:
    """−∇Φ(P) = P⁻¹W_iP⁻¹ − W_p (eq. 19) as a dense n × n matrix, for the l × l projections."""
    P = struct.P_of_x(x, f_max)
    B = np.linalg.inv(P)
    return B @ weights.W_i @ B - weights.W_p
