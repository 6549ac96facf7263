"""``QuantumLayer``: the Q-policy as a ``torch.nn.Module`` (float64, CPU).

The forward pass and the gradients (to the parameters and to the inputs) are computed by the
Rust policy (qsim's adjoint method) through :class:`qmdrl.QuantumPolicy`; this module only
moves tensors to and from numpy. A drop-in for a TorchQuantum Q-layer + readout in a PyTorch
training loop.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from qmdrl._qmdrl import QuantumPolicy


class _QuantumFunction(torch.autograd.Function):
    """``Q = policy(x; weight)`` with the vector-Jacobian product from Rust."""

    @staticmethod
    def forward(ctx, x: torch.Tensor, weight: torch.Tensor, policy: QuantumPolicy):
        x_np = x.detach().cpu().numpy()
        w_np = weight.detach().cpu().numpy()
        ctx.save_for_backward(x, weight)
        ctx.policy = policy
        return torch.from_numpy(policy.forward(x_np, w_np))

    @staticmethod
    def backward(ctx, grad_out: torch.Tensor):
        x, weight = ctx.saved_tensors
        grad_params, grad_obs = ctx.policy.vjp(
            x.detach().cpu().numpy(),
            grad_out.detach().cpu().numpy(),
            weight.detach().cpu().numpy(),
        )
        grad_x = torch.from_numpy(grad_obs) if ctx.needs_input_grad[0] else None
        grad_w = torch.from_numpy(grad_params) if ctx.needs_input_grad[1] else None
        return grad_x, grad_w, None


class QuantumLayer(torch.nn.Module):
    """The paper's Q-policy as a layer: ``(B, D) -> (B, A)`` action values.

    Args:
        obs_dim: input features ``D``.
        n_actions: actions ``A`` (= qubits).
        config: the ``[policy.quantum]`` options as a dict (``None``: defaults: one ``u3cu3``
            layer per re-upload, RY encoder, trainable head, adjoint gradients).
        seed: seed of the initial angles (uniform in [-pi, pi]; head ``w = 1, b = 0``).

    ``weight`` (float64) holds the angles in circuit order, then the head ``w``, ``b``; see
    ``qpolicy::quantum``. Inputs are cast to float64 (gradients flow back through the cast).
    """

    def __init__(
        self,
        obs_dim: int = 16,
        n_actions: int = 5,
        config: dict[str, Any] | None = None,
        seed: int = 0,
    ) -> None:
        super().__init__()
        self.policy = QuantumPolicy(config, obs_dim=obs_dim, n_actions=n_actions, seed=seed)
        self.weight = torch.nn.Parameter(
            torch.from_numpy(np.array(self.policy.params, dtype=np.float64))
        )

    @property
    def obs_dim(self) -> int:
        """Input features ``D``."""
        return self.policy.obs_dim

    @property
    def n_actions(self) -> int:
        """Actions ``A``."""
        return self.policy.n_actions

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Action values of the batch ``x`` (``B x D``)."""
        return _QuantumFunction.apply(x.to(torch.float64), self.weight, self.policy)

    def extra_repr(self) -> str:
        return f"obs_dim={self.obs_dim}, n_actions={self.n_actions}, params={self.weight.numel()}"
