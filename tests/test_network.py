"""The Q-network of Fig. 3: sizes, the two forms agree, batch normalisation, the hand-written backward pass."""

import numpy as np
import pytest
import torch

from famula_lib.learner.mlp import activation_grad, elu, mlp_backward, mlp_train_forward
from famula_lib.learner.network import QNetwork, StackedQNetwork, dead_unit_fraction, parameter_count

torch.set_num_threads(1)  # the project's default (one thread per process); 2-core CI


def _gens(n, seed=0):
    return [torch.Generator().manual_seed(seed + r) for r in range(n)]


def test_parameter_count_of_fig3():
    # 10 inputs, 5 x 96 ELU, 6 outputs: the pilot's "~38,900 parameters"
    assert parameter_count(10) == 10 * 96 + 96 + 4 * (96 * 96 + 96) + 96 * 6 + 6 == 38886
    net = StackedQNetwork(3, 10)
    assert net.parameter_count() == 38886
    assert sum(p.numel() for p in net.parameters()) == 3 * 38886
    assert QNetwork(10).parameter_count() == 38886
    assert [tuple(w.shape) for w in net.weights] == [(3, 10, 96)] + [(3, 96, 96)] * 4 + [(3, 96, 6)]


def test_elu_and_its_gradient():
    x = torch.linspace(-6, 6, 1001, dtype=torch.float32, requires_grad=True)
    y = elu(x)
    torch.testing.assert_close(y, torch.nn.functional.elu(x), atol=1e-6, rtol=0)
    (g,) = torch.autograd.grad(y.sum(), x)
    torch.testing.assert_close(activation_grad(y.detach(), "elu"), g, atol=1e-6, rtol=0)
    r = torch.relu(x.detach())
    assert torch.equal(activation_grad(r, "relu"), (x.detach() > 0).float())


@pytest.mark.parametrize("activation", ["elu", "relu"])
def test_single_network_form_equals_stacked(activation):
    torch.manual_seed(0)
    stacked = StackedQNetwork(4, 10, activation=activation, generators=_gens(4))
    x = torch.rand(4, 32, 10) * 0.4
    with torch.no_grad():
        q_batch = stacked(x, mode="batch", update_stats=True)  # also sets the running statistics
        q_run = stacked(x, mode="running")
    for r in range(4):
        net = stacked.network(r)
        with torch.no_grad():
            torch.testing.assert_close(net(x[r]), q_run[r], atol=1e-5, rtol=1e-5)  # eval: running statistics
            net.train()
            net.stat_updates.zero_()
            torch.testing.assert_close(net(x[r]), q_batch[r], atol=1e-5, rtol=1e-5)  # train: batch statistics
            net.eval()
            torch.testing.assert_close(net(x[r, 0]), q_run[r, 0], atol=1e-5, rtol=1e-5)  # one state


def test_batch_normalisation_per_network():
    net = StackedQNetwork(3, 4)
    x = torch.randn(3, 32, 4) * torch.tensor([1.0, 5.0, 0.1])[:, None, None] + 3.0
    xn = net.normalise(x, "batch")
    torch.testing.assert_close(xn.mean(dim=1), torch.zeros(3, 4), atol=1e-5, rtol=0)
    # unit variance up to eps = 1e-3 against each network's own variance
    var = x.var(dim=1, correction=0)
    torch.testing.assert_close(xn.var(dim=1, correction=0), var / (var + net.bn_eps), atol=1e-4, rtol=1e-4)


def test_running_statistics_start_at_first_batch_then_average():
    net = StackedQNetwork(2, 3, bn_momentum=0.01)
    assert torch.equal(net.running_mean, torch.zeros(2, 1, 3)) and torch.equal(net.running_var, torch.ones(2, 1, 3))
    x1 = torch.randn(2, 32, 3) + 2
    net.normalise(x1, "batch", update_stats=True)
    torch.testing.assert_close(net.running_mean, x1.mean(dim=1, keepdim=True))
    torch.testing.assert_close(net.running_var, x1.var(dim=1, keepdim=True, correction=1))
    x2 = torch.randn(2, 32, 3) - 1
    net.normalise(x2, "batch", update_stats=True)
    expected = 0.99 * x1.mean(dim=1, keepdim=True) + 0.01 * x2.mean(dim=1, keepdim=True)
    torch.testing.assert_close(net.running_mean, expected)
    assert int(net.stat_updates) == 2


def test_acting_on_one_state_uses_running_statistics():
    net = QNetwork(10)
    net.train()
    with pytest.raises(ValueError, match="at least 2 states"):
        net(torch.rand(1, 10))
    net.eval()
    assert net(torch.rand(10)).shape == (6,)


def test_copy_includes_normalisation_statistics():
    a = StackedQNetwork(2, 10, generators=_gens(2))
    b = StackedQNetwork(2, 10, generators=_gens(2, seed=100))
    a.normalise(torch.rand(2, 32, 10), "batch", update_stats=True)
    b.copy_from(a)
    for pa, pb in zip(a.parameters(), b.parameters()):
        assert torch.equal(pa, pb)
    assert torch.equal(a.running_mean, b.running_mean) and torch.equal(a.running_var, b.running_var)
    x = torch.rand(2, 5, 10)
    with torch.no_grad():
        assert torch.equal(a(x), b(x))


def test_initialisation_is_per_network():
    # network r of a batch is the network built alone from the same generator seed
    batch = StackedQNetwork(3, 10, generators=_gens(3))
    alone = StackedQNetwork(1, 10, generators=[torch.Generator().manual_seed(2)])
    for wb, wa in zip(batch.parameters(), alone.parameters()):
        assert torch.equal(wb[2], wa[0])
    bound = 1 / np.sqrt(10)
    assert batch.weights[0].abs().max() <= bound


@pytest.mark.parametrize("activation", ["elu", "relu"])
@pytest.mark.parametrize("dropout", [False, True])
def test_hand_written_backward_equals_autograd(activation, dropout):
    torch.manual_seed(1)
    net = StackedQNetwork(3, 10, activation=activation, generators=_gens(3))
    ws = [w.detach().clone().requires_grad_() for w in net.weights]
    bs = [b.detach().clone().requires_grad_() for b in net.biases]
    x = torch.randn(3, 48, 10)
    n_train = 32
    masks = None
    if dropout:
        masks = [(torch.rand(3, n_train, 96) >= 0.5).float() * 2.0 for _ in range(5)]
    q, inputs, gates = mlp_train_forward(ws, bs, x, activation, masks, n_train)
    upstream = torch.randn(3, n_train, 6)
    loss = (q[:, :n_train] * upstream).sum()
    auto = torch.autograd.grad(loss, ws + bs)
    with torch.no_grad():
        gw, gb = mlp_backward([w.detach() for w in ws], [t.detach() for t in inputs], [t.detach() for t in gates],
                              upstream)
    for mine, ref in zip(gw + gb, auto):
        torch.testing.assert_close(mine, ref, atol=1e-5, rtol=1e-4)
    # the evaluated-only rows are the plain forward pass (no dropout)
    with torch.no_grad():
        h = x[:, n_train:]
        for i, (w, b) in enumerate(zip(ws, bs)):
            h = torch.bmm(h, w) + b
            if i < 5:
                h = elu(h) if activation == "elu" else torch.relu(h)
        torch.testing.assert_close(q[:, n_train:], h, atol=1e-5, rtol=1e-5)


def test_dead_unit_fraction_relu_vs_elu():
    states = torch.rand(200, 10)
    for activation in ("relu", "elu"):
        net = QNetwork(10, activation=activation)
        with torch.no_grad():
            net.linears[0].bias[:24] = -100.0  # 24 of the first layer's 96 units never activate
        frac = float(dead_unit_fraction(net, states))
        base = QNetwork(10, activation=activation)
        base.load_state_dict({k: v for k, v in net.state_dict().items()})
        with torch.no_grad():
            base.linears[0].bias[:24] = 0.0
        # the 24 forced units count, and the fraction rises by at least as many as were alive before
        assert frac >= 24 / 480 and frac > float(dead_unit_fraction(base, states))
        assert frac < 0.5
    stacked = StackedQNetwork(2, 10, activation="relu")
    with torch.no_grad():
        stacked.biases[0][0, 0, :48] = -100.0
    fr = dead_unit_fraction(stacked, states)
    assert fr.shape == (2,) and fr[0] >= 48 / 480 and fr[1] < fr[0]
    assert torch.allclose(fr[0], dead_unit_fraction(stacked.network(0), states))


def test_bad_input():
    with pytest.raises(ValueError, match="R must be an integer >= 1"):
        StackedQNetwork(0, 10)
    with pytest.raises(ValueError, match="unknown activation"):
        StackedQNetwork(1, 10, activation="tanh")
    with pytest.raises(ValueError, match="unknown activation"):
        QNetwork(10, activation="sigmoid")
    with pytest.raises(ValueError, match="hidden must be"):
        QNetwork(10, hidden=-3)
    with pytest.raises(ValueError, match="dropout_rate"):
        QNetwork(10, dropout_rate=-0.1)
    net = StackedQNetwork(2, 10)
    with pytest.raises(ValueError, match=r"shape \(R=2, B, obs_dim=10\)"):
        net(torch.rand(2, 5, 9))
    with pytest.raises(ValueError, match=r"shape \(R=2, B, obs_dim=10\)"):
        net(torch.rand(3, 5, 10))
    with pytest.raises(ValueError, match="obs_dim=10"):
        QNetwork(10)(torch.rand(4, 8))
    with pytest.raises(ValueError, match="unknown normalisation"):
        net(torch.rand(2, 5, 10), mode="layer")
