"""SE(3) helpers in torch, batched: hat, exp and log of twists, adjoints.

Twists are ``ξ = (v, ω)`` (translation first, metres and radians), perturbations act on the
right, in the body frame: ``T' = T · exp(ξ^)``, so a pose's noise is expressed in its own axes.
"""
from __future__ import annotations

import torch

__all__ = ["adjoint", "se3_exp", "se3_log", "skew"]


def skew(w: torch.Tensor) -> torch.Tensor:
    """``w^``: ``... x 3 -> ... x 3 x 3`` with ``w^ u = w × u``."""
    zero = torch.zeros_like(w[..., 0])
    return torch.stack([torch.stack([zero, -w[..., 2], w[..., 1]], -1),
                        torch.stack([w[..., 2], zero, -w[..., 0]], -1),
                        torch.stack([-w[..., 1], w[..., 0], zero], -1)], -2)


def _coefficients(theta: torch.Tensor):
    """``a = sin θ / θ``, ``b = (1 − cos θ) / θ²``, ``c = (θ − sin θ) / θ³`` (Taylor near 0)."""
    small = theta < 1e-4
    t = torch.where(small, torch.ones_like(theta), theta)
    t2 = theta * theta
    a = torch.where(small, 1 - t2 / 6, torch.sin(t) / t)
    b = torch.where(small, 0.5 - t2 / 24, (1 - torch.cos(t)) / (t * t))
    c = torch.where(small, 1.0 / 6 - t2 / 120, (t - torch.sin(t)) / (t * t * t))
    return a, b, c


def se3_exp(twist: torch.Tensor) -> torch.Tensor:
    """``exp(ξ^)``: ``... x 6 -> ... x 4 x 4``.

    ``R = I + a W + b W²``, ``p = (I + b W + c W²) v`` with ``W = ω^``, ``θ = |ω|`` (Rodrigues).
    """
    v, w = twist[..., :3], twist[..., 3:]
    a, b, c = (x[..., None, None] for x in _coefficients(w.norm(dim=-1)))
    W = skew(w)
    W2 = W @ W
    eye = torch.eye(3, dtype=twist.dtype, device=twist.device).expand(W.shape)
    out = torch.zeros(*twist.shape[:-1], 4, 4, dtype=twist.dtype, device=twist.device)
    out[..., :3, :3] = eye + a * W + b * W2
    out[..., :3, 3] = ((eye + b * W + c * W2) @ v.unsqueeze(-1)).squeeze(-1)
    out[..., 3, 3] = 1.0
    return out


def se3_log(pose: torch.Tensor) -> torch.Tensor:
    """``log(T)^∨``: ``... x 4 x 4 -> ... x 6``, the inverse of ``se3_exp`` for rotations below π.

    ``ω = θ / (2 sin θ) · vee(R − Rᵀ)``, ``v = V⁻¹ p`` with
    ``V⁻¹ = I − W/2 + (1 − a / (2b)) / θ² · W²``.
    """
    R, p = pose[..., :3, :3], pose[..., :3, 3]
    cos = ((R.diagonal(dim1=-2, dim2=-1).sum(-1) - 1) / 2).clamp(-1.0, 1.0)
    theta = torch.arccos(cos)
    vee = torch.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], -1)
    a, b, _ = _coefficients(theta)
    w = vee / (2 * a).unsqueeze(-1)
    W = skew(w)
    small = theta < 1e-4
    t = torch.where(small, torch.ones_like(theta), theta)
    k = torch.where(small, torch.full_like(theta, 1.0 / 12), (1 - a / (2 * b)) / (t * t))
    eye = torch.eye(3, dtype=pose.dtype, device=pose.device).expand(W.shape)
    v = ((eye - W / 2 + k[..., None, None] * (W @ W)) @ p.unsqueeze(-1)).squeeze(-1)
    return torch.cat([v, w], dim=-1)


def adjoint(pose: torch.Tensor) -> torch.Tensor:
    """``Ad_T``: ``... x 4 x 4 -> ... x 6 x 6``, ``[[R, p^ R], [0, R]]`` for twists ``(v, ω)``.

    ``T exp(ξ^) T⁻¹ = exp((Ad_T ξ)^)``: it carries a twist from the frame ``T`` points to into
    the frame ``T`` is expressed in.
    """
    R, p = pose[..., :3, :3], pose[..., :3, 3]
    out = torch.zeros(*pose.shape[:-2], 6, 6, dtype=pose.dtype, device=pose.device)
    out[..., :3, :3] = R
    out[..., :3, 3:] = skew(p) @ R
    out[..., 3:, 3:] = R
    return out
