"""The metalearner of §V: a perceptron metapolicy per base power parameter, trained by G(PO)MDP.

Metapolicy, eqs. (15)-(19). Θ has shape (2, 2): row 0 the weights Θ_1,i, row 1 the biases Θ_2,i;
column 0 is P_target, column 1 R_T. With state s_μ = d/d_max of the trial just flown,

    u_μ,i ~ N(tanh(Θ_1,i·s_μ + Θ_2,i), σ_μ²)                                      (17)
    ∇_{Θ_i} log π_μ = [s_μ·Z_i, Z_i],  Z_i = σ_μ⁻²(u_μ,i − tanh(a_i))(1 − tanh²(a_i))   (18-19)

(the paper prints (1 − tanh)²; the derivative of tanh is 1 − tanh²). One μ-step may carry one
action per sensor node, all in the same state: the joint policy is the product of the nodes'
policies under the shared Θ, so the joint eligibility is the sum over nodes.

The metareward of a μ-step is r_μ = r_{i+1} − r_i, eq. (20). Θ is updated once per run from the
run's μ-trajectory by G(PO)MDP, eq. (21), with Peters & Schaal's optimal baseline and sliding
windows.

The paper states no step rule for Θ (`STEP_RULES`, docs/MODEL.md "Θ's step rule"):

- ``plain``: Θ ← Θ + α_μ·ĝ/|ĝ|, the normalised step of eq. (6);
- ``natural`` (the default): ĝ is first preconditioned by the Fisher information of π_μ over the
  run's μ-states, column by column (the two base parameters' actions are independent, so F is
  block-diagonal), ĝ_nat,i = F_i⁻¹ ĝ_i with

      F_i = ⟨ n_k (1 − m_k,i²)² / σ_μ² · x_k x_kᵀ ⟩_k,   x_k = [s_μ,k, 1],  m_k,i = tanh(a_k,i)

  (n_k = the μ-actions of step k, one per node), then the same α_μ-normalised step (Peters &
  Schaal's natural gradient, whom the paper cites for its baseline). The input x is not centred
  (s_μ ∈ [0.5, 1.3]), so the weight and the bias gradients are nearly collinear and the plain
  step moves both together; F⁻¹ separates them. F_i is regularised by a ridge of
  ``ridge`` × its mean diagonal (scale-free; a run whose μ-states are all equal has a singular
  F_i); a column with F_i = 0 (tanh saturated at every state) takes no natural step.
"""

from __future__ import annotations

import numpy as np

from ferry_gcs.learning.learners.reinforce import ascend
from ferry_gcs.learning.types import FloatArray

__all__ = [
    "STEP_RULES",
    "TRANSFER_THETA",
    "fisher_information",
    "gpomdp_gradient",
    "meta_grad_log_prob",
    "meta_log_prob",
    "meta_update",
    "metapolicy_mean",
    "natural_gradient",
    "row_norms",
    "sample_meta_action",
    "scale_to_length",
]

TRANSFER_THETA: FloatArray = np.array([[1.70, -1.16], [-1.61, 1.34]])
"""Eq. (22): the single-node Autodetect metapolicy the paper transfers to five nodes."""

STEP_RULES: tuple[str, ...] = ("natural", "plain")
"""Θ's step rules (module docstring); the first is the default of ``LearnerConfig``."""


def _activation(theta: FloatArray, s_mu: float) -> FloatArray:
    return np.asarray(theta[0], dtype=np.float64) * s_mu + np.asarray(theta[1], dtype=np.float64)


def metapolicy_mean(theta: FloatArray, s_mu: float) -> FloatArray:
    """Mean μ-action tanh(Θ_1·s_μ + Θ_2), eq. (17), shape (2,): [ΔP_target, ΔR_T] directions.

    Parameters
    ----------
    theta : ndarray, shape (2, 2)
        Θ (row 0 weights, row 1 biases; columns P_target, R_T).
    s_mu : float
        μ-state d/d_max of the trial just flown, eq. (15) [-].
    """
    return np.tanh(_activation(theta, s_mu))


def sample_meta_action(
    theta: FloatArray, s_mu: float, sigma: float, n_nodes: int, *, rng: np.random.Generator
) -> FloatArray:
    """Draw one μ-action per node, eq. (17): shape (n_nodes, 2)."""
    return metapolicy_mean(theta, s_mu) + sigma * rng.standard_normal((n_nodes, 2))


def meta_log_prob(theta: FloatArray, s_mu: float, u_mu: FloatArray, sigma: float) -> float:
    """Joint log π_μ of the μ-actions u_μ, shape (2,) or (n_nodes, 2), eq. (17)."""
    diff = np.atleast_2d(np.asarray(u_mu, dtype=np.float64)) - metapolicy_mean(theta, s_mu)
    return float(np.sum(-0.5 * diff**2 / sigma**2 - np.log(sigma * np.sqrt(2.0 * np.pi))))


def meta_grad_log_prob(
    theta: FloatArray, s_mu: float, u_mu: FloatArray, sigma: float
) -> FloatArray:
    """∇_Θ log π_μ, eqs. (18)-(19) with 1 − tanh², summed over nodes: shape (2, 2)."""
    mean = metapolicy_mean(theta, s_mu)
    u = np.atleast_2d(np.asarray(u_mu, dtype=np.float64))
    z = np.sum((u - mean) / sigma**2 * (1.0 - mean**2), axis=0)
    return np.stack([s_mu * z, z])


def scale_to_length(step: FloatArray, length: float) -> FloatArray:
    """Rescale each row of ``step`` (shape (n, k)) to 2-norm ``length``; zero rows stay zero.

    §V-D sets all update magnitudes equal: a μ-action is applied as a step of length α_e.
    """
    step = np.atleast_2d(np.asarray(step, dtype=np.float64))
    norm = row_norms(step)
    return np.where(norm > 0.0, step * length / np.where(norm > 0.0, norm, 1.0), 0.0)


def row_norms(a: FloatArray) -> FloatArray:
    """The 2-norm of each row of a 2-D float array, shape (n, 1).

    The very sum ``np.linalg.norm(a, axis=1, keepdims=True)`` computes (sqrt of add.reduce of
    a·a), bit for bit, without its argument handling, which costs more than the sum on the
    learners' 1–5 rows (every lane's agent takes a few per trial).
    """
    return np.sqrt(np.add.reduce(a * a, axis=1, keepdims=True))


def gpomdp_gradient(
    grad_log_probs: FloatArray, metarewards: FloatArray, *, gamma: float, window: int
) -> FloatArray:
    """G(PO)MDP gradient, eq. (21), over sliding windows of one μ-trajectory (§V-C).

    The trajectory of L μ-steps is cut into L windows, one starting at each step j and covering
    steps j … j+n (p = 0 … n relative to the start, truncated at the end), so the smallest
    kept credit is γ^n ≥ 0.05 (γ = 0.25, n = 2). Each window is a trajectory of eq. (21):

        ĝ_h = ⟨ Σ_p (Σ_{k≤p} ∇_h log π_k)(γ^p r_p − b_p,h) ⟩,
        b_p,h = ⟨ (Σ_{k≤p} ∇_h log π_k)² γ^p r_p ⟩ / ⟨ (Σ_{k≤p} ∇_h log π_k)² ⟩

    (the optimal per-step baseline of Peters & Schaal 2008, [26]); ⟨·⟩ is the mean over windows.

    Parameters
    ----------
    grad_log_probs : ndarray, shape (L, ...)
        ∇_Θ log π_μ of each μ-step (any trailing parameter shape).
    metarewards : ndarray, shape (L,)
        r_μ of each μ-step, eq. (20).
    gamma : float
        Credit discount γ [-].
    window : int
        n: the last discount exponent kept in a window (window = n + 1 steps).

    Returns
    -------
    ndarray, shape grad_log_probs.shape[1:]
        ĝ (zeros for an empty trajectory).
    """
    grads = np.asarray(grad_log_probs, dtype=np.float64)
    r = np.asarray(metarewards, dtype=np.float64)
    n_steps = r.shape[0]
    if grads.shape[0] != n_steps:
        raise ValueError(f"{grads.shape[0]} eligibilities for {n_steps} metarewards")
    if n_steps == 0:
        return np.zeros(grads.shape[1:])
    flat = grads.reshape(n_steps, -1)
    span = min(window + 1, n_steps)
    starts = np.arange(n_steps)[:, None]
    idx = starts + np.arange(span)[None, :]  # (L windows, span)
    valid = idx < n_steps
    idx_c = np.minimum(idx, n_steps - 1)
    # cum[j, p] = Σ_{k=0..p} ∇ log π of window j's k-th step; masked past the trajectory end.
    cum = np.cumsum(flat[idx_c] * valid[..., None], axis=1)
    credit = (gamma ** np.arange(span))[None, :] * r[idx_c] * valid  # γ^p r_p
    w = cum**2 * valid[..., None]
    w_sum = w.sum(axis=0)
    safe = np.where(w_sum > 0.0, w_sum, 1.0)
    baseline = np.where(w_sum > 0.0, np.sum(w * credit[..., None], axis=0) / safe, 0.0)
    terms = cum * (credit[..., None] - baseline[None]) * valid[..., None]
    gradient: FloatArray = (terms.sum(axis=(0, 1)) / n_steps).reshape(grads.shape[1:])
    return gradient


def fisher_information(
    theta: FloatArray, s_mu: FloatArray, sigma: float, n_actions: FloatArray | None = None
) -> FloatArray:
    """Fisher information of π_μ per base parameter, averaged over μ-states: shape (2, 2, 2).

    F[i] = ⟨ n_k (1 − tanh²(Θ_1,i·s_k + Θ_2,i))² / σ_μ² · x_k x_kᵀ ⟩_k with x_k = [s_k, 1]
    (module docstring): the expected outer product of eq. (18)-(19)'s score for column i.

    Parameters
    ----------
    theta : ndarray, shape (2, 2)
        Θ (row 0 weights, row 1 biases; columns P_target, R_T).
    s_mu : ndarray, shape (L,)
        The μ-states of the run's μ-steps.
    sigma : float
        σ_μ.
    n_actions : ndarray, shape (L,), optional
        μ-actions (nodes) per step, each an independent draw under the shared Θ (default 1).
    """
    s = np.asarray(s_mu, dtype=np.float64).ravel()
    n = np.ones_like(s) if n_actions is None else np.asarray(n_actions, dtype=np.float64).ravel()
    if s.size == 0:
        return np.zeros((2, 2, 2))
    m = np.tanh(
        np.asarray(theta[0], dtype=np.float64)[None, :] * s[:, None]
        + np.asarray(theta[1], dtype=np.float64)[None, :]
    )  # (L, 2)
    weight = n[:, None] * (1.0 - m**2) ** 2 / sigma**2  # (L, 2)
    x = np.stack([s, np.ones_like(s)], axis=1)  # (L, 2)
    outer = x[:, :, None] * x[:, None, :]  # (L, 2, 2)
    fisher: FloatArray = np.einsum("li,ljk->ijk", weight, outer) / s.size
    return fisher


def natural_gradient(grad: FloatArray, fisher: FloatArray, *, ridge: float) -> FloatArray:
    """ĝ_nat: column i of ĝ (shape (2, 2), rows weight/bias) solved against F_i + λ_i·I.

    λ_i = ``ridge`` × the mean diagonal of F_i; a column whose F_i is 0 gets 0.
    """
    g = np.asarray(grad, dtype=np.float64)
    out = np.zeros_like(g)
    for i in range(g.shape[1]):
        f = np.asarray(fisher[i], dtype=np.float64)
        scale = float(np.trace(f)) / f.shape[0]
        if scale > 0.0:
            out[:, i] = np.linalg.solve(f + ridge * scale * np.eye(f.shape[0]), g[:, i])
    return out


def meta_update(
    theta: FloatArray,
    grad: FloatArray,
    *,
    rule: str,
    step: float,
    s_mu: FloatArray,
    n_actions: FloatArray,
    sigma: float,
    ridge: float,
) -> FloatArray:
    """Θ after one run: the α_μ-normalised step along ĝ (``plain``) or F⁻¹ĝ (``natural``).

    Parameters
    ----------
    theta, grad : ndarray, shape (2, 2)
        Θ and the run's G(PO)MDP gradient ĝ (eq. 21).
    rule : str
        One of `STEP_RULES`.
    step : float
        α_μ: the 2-norm of the change of Θ (0 change when the direction is 0).
    s_mu, n_actions : ndarray, shape (L,)
        The run's μ-states and μ-actions per step (the Fisher's sample; unused by ``plain``).
    sigma, ridge : float
        σ_μ and the Fisher ridge (`natural_gradient`).
    """
    if rule == "plain":
        direction = np.asarray(grad, dtype=np.float64)
    elif rule == "natural":
        fisher = fisher_information(theta, s_mu, sigma, n_actions)
        direction = natural_gradient(grad, fisher, ridge=ridge)
    else:
        raise ValueError(f"unknown metapolicy step rule {rule!r}; one of {', '.join(STEP_RULES)}")
    stepped: FloatArray = ascend(theta, direction, step_size=step)
    return stepped
