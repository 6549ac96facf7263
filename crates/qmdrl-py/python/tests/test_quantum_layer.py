"""QuantumLayer gradients: torch.autograd.gradcheck, and equality with PennyLane's gradient
of the same circuit (5 qubits, D = 16, so the last re-upload chunk holds one input)."""

from __future__ import annotations

import math

import numpy as np
import pennylane as qml
import pytest
import torch

import qmdrl
from qmdrl.torch import QuantumLayer, _QuantumFunction

Q, D, B = 5, 16, 4


def random_layer(seed: int) -> QuantumLayer:
    """A layer whose every parameter (angles and head) is random."""
    layer = QuantumLayer(obs_dim=D, n_actions=Q, seed=seed)
    rng = np.random.default_rng(seed)
    with torch.no_grad():
        layer.weight.copy_(torch.from_numpy(rng.uniform(-math.pi, math.pi, layer.weight.numel())))
    return layer


def test_gradcheck_parameters_and_inputs():
    layer = random_layer(1)
    x = torch.empty(B, D, dtype=torch.float64).uniform_(-1, 1, generator=torch.Generator().manual_seed(2))
    x.requires_grad_(True)
    w = layer.weight.detach().clone().requires_grad_(True)
    assert torch.autograd.gradcheck(
        lambda x, w: _QuantumFunction.apply(x, w, layer.policy), (x, w), eps=1e-6, atol=1e-7
    )


def pennylane_values(x: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    """The circuit of qpolicy::quantum written in PennyLane: per re-upload r, RY(pi x) on the
    wires of chunk r, then U3 on every wire and CU3 (controlled U3) on the ring (k, k+1 mod q);
    values w_a <Z_a> + b_a. Parameter order: angles in gate order, then w, then b."""
    reps = math.ceil(D / Q)
    n_angles = reps * 2 * Q * 3
    dev = qml.device("default.qubit", wires=Q)

    @qml.qnode(dev, interface="torch", diff_method="backprop")
    def circuit(xs, th):
        p = 0
        for r in range(reps):
            for k in range(min(Q, D - r * Q)):
                qml.RY(math.pi * xs[r * Q + k], wires=k)
            for k in range(Q):
                qml.U3(th[p], th[p + 1], th[p + 2], wires=k)
                p += 3
            for k in range(Q):
                qml.ctrl(qml.U3, control=k)(th[p], th[p + 1], th[p + 2], wires=(k + 1) % Q)
                p += 3
        return [qml.expval(qml.PauliZ(k)) for k in range(Q)]

    th, w, b = weight[:n_angles], weight[n_angles : n_angles + Q], weight[n_angles + Q :]
    z = torch.stack([torch.stack(list(circuit(x[i], th))) for i in range(x.shape[0])])
    return z * w + b


def test_values_and_gradients_equal_pennylane():
    layer = random_layer(3)
    rng = np.random.default_rng(4)
    x_np = rng.uniform(-1, 1, (B, D))
    g = torch.from_numpy(rng.normal(size=(B, Q)))  # a random upstream gradient

    x = torch.from_numpy(x_np).requires_grad_(True)
    values = layer(x)
    (values * g).sum().backward()

    x_ref = torch.from_numpy(x_np).requires_grad_(True)
    w_ref = layer.weight.detach().clone().requires_grad_(True)
    ref = pennylane_values(x_ref, w_ref)
    (ref * g).sum().backward()

    assert torch.allclose(values, ref.detach(), rtol=0, atol=1e-12)
    assert torch.allclose(layer.weight.grad, w_ref.grad, rtol=0, atol=1e-10)
    assert torch.allclose(x.grad, x_ref.grad, rtol=0, atol=1e-10)


def test_policy_params_are_a_live_numpy_view():
    p = qmdrl.QuantumPolicy(obs_dim=D, n_actions=Q, seed=0)
    obs = np.random.default_rng(0).uniform(-1, 1, (3, D))
    before = p.forward(obs)
    assert p.params is p.params and p.params.shape == (130,)  # 4 x (15 + 15) angles + 10 head
    p.params[-Q:] += 0.5  # the biases b_a are the last Q parameters
    assert np.allclose(p.forward(obs), before + 0.5, rtol=0, atol=1e-15)
    p.params = np.zeros(130)
    assert np.all(p.params == 0.0)


def test_vjp_matches_forward_batch_by_sample():
    """A batch gives the same values and summed parameter gradient as its samples one by one."""
    p = qmdrl.QuantumPolicy(obs_dim=D, n_actions=Q, seed=5)
    rng = np.random.default_rng(6)
    obs, g = rng.uniform(-1, 1, (3, D)), rng.normal(size=(3, Q))
    gp, gx = p.vjp(obs, g)
    parts = [p.vjp(obs[i : i + 1], g[i : i + 1]) for i in range(3)]
    assert np.allclose(gp, sum(q[0] for q in parts), rtol=0, atol=1e-12)
    assert np.allclose(gx, np.vstack([q[1] for q in parts]), rtol=0, atol=1e-14)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_layer_accepts_float32_inputs_and_returns_float64(dtype):
    layer = QuantumLayer(obs_dim=D, n_actions=Q, seed=0)
    out = layer(torch.zeros(2, D, dtype=dtype))
    assert out.dtype == torch.float64 and out.shape == (2, Q)


def test_pickle_and_deepcopy_keep_the_policy():
    import copy
    import pickle

    p = qmdrl.QuantumPolicy(obs_dim=D, n_actions=Q, seed=8)
    p.params[:3] = [0.1, 0.2, 0.3]  # a change made through the numpy view travels too
    obs = np.random.default_rng(9).uniform(-1, 1, (2, D))
    for clone in [pickle.loads(pickle.dumps(p)), copy.deepcopy(p)]:
        assert clone is not p and clone.params is not p.params
        assert np.array_equal(clone.params, p.params)
        assert np.array_equal(clone.forward(obs), p.forward(obs))


def test_vjp_after_forward_uses_the_current_parameters_and_inputs():
    """vjp reuses the preceding forward pass only when inputs and parameters are unchanged."""
    rng = np.random.default_rng(10)
    obs, other, g = rng.uniform(-1, 1, (3, D)), rng.uniform(-1, 1, (3, D)), rng.normal(size=(3, Q))
    fresh = qmdrl.QuantumPolicy(obs_dim=D, n_actions=Q, seed=11)
    p = qmdrl.QuantumPolicy(obs_dim=D, n_actions=Q, seed=11)
    p.forward(obs)
    expected = fresh.vjp(other, g)
    got = p.vjp(other, g)  # other inputs than the forward's
    assert all(np.array_equal(a, b) for a, b in zip(got, expected))
    p.forward(obs)
    p.params[0] += 0.25  # an optimiser step between forward and vjp
    fresh.params[0] += 0.25
    got, expected = p.vjp(obs, g), fresh.vjp(obs, g)
    assert all(np.array_equal(a, b) for a, b in zip(got, expected))
