"""The DANTE network."""

import numpy as np
import pytest
import torch

from dante import Frame
from dante.learn.checkpoint import DanteModel
from dante.learn.model import Dante, DanteConfig

from helpers import random_frame


def affinities(net: Dante, frame: Frame):
    """(N, N) affinities of one network as the checkpoint computes them, every pair with all as context."""
    return DanteModel(net.config, [net]).affinity_matrix(frame, crowd=False)


@pytest.fixture
def model():
    torch.manual_seed(0)
    m = Dante(DanteConfig(angles=(0, 1)))
    m.train()  # give batch norm running statistics that are not the identity
    with torch.no_grad():
        for _ in range(3):
            m(torch.randn(64, 6, m.config.n_features))
    return m.eval()


@pytest.mark.parametrize("n", [2, 3, 7, 30])
def test_any_crowd_size_gives_a_symmetric_matrix(model, n):
    """N >= 2 people give an (N, N) symmetric matrix of affinities in [0, 1] with a zero diagonal."""
    A = affinities(model, random_frame(n))
    assert A.shape == (n, n) and np.allclose(A, A.T)
    assert (A >= 0).all() and (A <= 1).all() and np.all(np.diag(A) == 0)


def test_context_is_permutation_invariant(model):
    """Reordering people changes nothing but the order of the matrix."""
    f = random_frame(6, seed=1)
    perm = np.array([3, 0, 5, 1, 4, 2])
    g = Frame("0", 0.0, tuple(f.ids[k] for k in perm), f.positions[perm], f.angles[perm])
    assert np.allclose(affinities(model, f)[np.ix_(perm, perm)], affinities(model, g), atol=1e-6)


def test_context_changes_the_affinity_and_nocontext_ignores_it(model):
    """Moving a third person changes a_01 with context, not without."""
    f = random_frame(3, seed=2)
    moved = Frame("0", 0.0, f.ids, f.positions + [[0, 0], [0, 0], [1.5, -1]], f.angles)
    assert not np.isclose(affinities(model, f)[0, 1], affinities(model, moved)[0, 1])
    plain = Dante(DanteConfig(angles=(0, 1), use_context=False)).eval()
    assert np.isclose(affinities(plain, f)[0, 1], affinities(plain, moved)[0, 1])


def test_padding_masks_absent_people(model):
    """A padded context person that the mask hides does not change the logits."""
    x = torch.randn(4, 5, model.config.n_features)
    padded = torch.cat([x, torch.randn(4, 2, model.config.n_features) * 50], dim=1)
    mask = torch.zeros(4, 5, dtype=torch.bool)
    mask[:, :3] = True
    assert torch.allclose(model(x), model(padded, mask), atol=1e-5)


def test_config_round_trips_through_a_dict():
    """DanteConfig rebuilds from its dict (tuples restored from lists)."""
    c = DanteConfig(angles=(0, 1), dyad=(8,), use_context=False)
    d = {k: list(v) if isinstance(v, tuple) else v for k, v in c.to_dict().items()}
    assert DanteConfig.from_dict(d) == c


@pytest.mark.parametrize("n,masked", [(2, False), (7, False), (7, True)])
def test_fast_inference_equals_the_module_in_eval_mode(model, n, masked):
    """eval_logits (batch norm folded, person-major pooling) gives forward()'s logits, masks included."""
    x = torch.randn(40, n, model.config.n_features)
    mask = torch.rand(40, n - 2) > 0.3 if masked else None
    with torch.no_grad():
        assert torch.allclose(model.eval_logits(x, mask), model(x, mask), atol=1e-5)


@pytest.mark.slow
def test_fast_inference_follows_weights_changed_after_it_ran(model):
    """The folded layers are rebuilt after training steps or a loaded state dict, never stale."""
    x = torch.randn(40, 5, model.config.n_features)
    before = model.eval_logits(x)
    model.train()
    optimiser = torch.optim.SGD(model.parameters(), lr=0.5)
    model(x).sum().backward()
    optimiser.step()  # also updates the batch-norm statistics
    model.eval()
    stepped = model.eval_logits(x)
    assert not torch.allclose(before, stepped)
    with torch.no_grad():
        assert torch.allclose(stepped, model(x), atol=1e-5)
    other = type(model)(model.config).eval()
    model.load_state_dict(other.state_dict())
    with torch.no_grad():
        assert torch.allclose(model.eval_logits(x), other(x), atol=1e-5)
