"""The clusterers: Dominant Sets, average linkage and log-odds correlation clustering."""


import numpy as np
import pytest

from dante.learn.clustering import CLUSTERERS, cluster, cluster_groups, dominant_sets, log_odds, logit, replicator

from helpers import partitions


def blocks(sizes, inside=0.9, outside=0.1, noise=0.05, seed=0):
    rng = np.random.default_rng(seed)
    labels = np.repeat(np.arange(len(sizes)), sizes)
    A = np.where(labels[:, None] == labels[None], inside, outside) + rng.uniform(-noise, noise, (len(labels),) * 2)
    A = np.clip((A + A.T) / 2, 0, 1)
    np.fill_diagonal(A, 0)
    return A, labels


def same_partition(a, b):
    return np.array_equal(a[:, None] == a[None], b[:, None] == b[None])


@pytest.mark.parametrize("method", list(CLUSTERERS))
def test_clear_groups_are_found(method):
    """Blocks of high affinity come out as groups; a lone person stays alone."""
    A, labels = blocks([3, 2, 4, 1])
    assert same_partition(cluster(A, method, 0.5), labels)


@pytest.mark.parametrize("method", list(CLUSTERERS))
@pytest.mark.parametrize("n", [0, 1, 2])
def test_tiny_frames(method, n):
    """N = 0, 1, 2 give a partition; two people with high affinity are a pair."""
    A = np.full((n, n), 0.9)
    np.fill_diagonal(A, 0)
    labels = cluster(A, method, 0.5)
    assert len(labels) == n
    if n == 2:
        assert labels[0] == labels[1]
        assert cluster(np.array([[0, 0.1], [0.1, 0]]), method, 0.5).tolist() == [0, 1]


@pytest.mark.parametrize("method", list(CLUSTERERS))
def test_deterministic_and_threshold_monotone(method):
    """Same input, same output; a higher threshold never joins people a lower one kept apart, and one
    above every affinity leaves everyone alone."""
    A, _ = blocks([3, 3], noise=0.2, seed=3)
    assert np.array_equal(cluster(A, method, 0.5), cluster(A.copy(), method, 0.5))
    groups = [len(set(cluster(A, method, t))) for t in np.linspace(0.05, 0.95, 19)]
    assert groups == sorted(groups) and groups[0] < groups[-1]
    assert len(set(cluster(A, method, 0.99))) == 6


def test_replicator_starts_at_the_barycentre_and_finds_the_densest_set():
    """Replicator dynamics concentrate on the most coherent block."""
    A, labels = blocks([2, 4], inside=0.8, seed=1)
    x = replicator(A)
    assert set(np.flatnonzero(x > 1e-3)) == set(np.flatnonzero(labels == 1))


def test_dominant_sets_threshold_stops_peeling():
    """A group whose coherence is below the threshold is not peeled off."""
    A, _ = blocks([3, 3], inside=0.6, outside=0.05, noise=0.0)
    assert len(set(dominant_sets(A, 0.5))) == 2
    assert len(set(dominant_sets(A, 0.7))) == 6


def test_log_odds_reaches_the_exact_optimum_on_small_frames():
    """Log-odds clustering equals brute force over all partitions of 6 people."""
    rng = np.random.default_rng(7)
    for _ in range(20):
        A = rng.uniform(0, 1, (6, 6))
        A = (A + A.T) / 2
        W = logit(A) - logit(0.5)
        np.fill_diagonal(W, 0)
        def value(labels, W=W):
            return (W * (labels[:, None] == labels[None])).sum()

        best = max(value(np.array([next(k for k, g in enumerate(p) if i in g) for i in range(6)]))
                   for p in partitions(list(range(6))))
        assert value(log_odds(A, 0.5)) >= best - 1e-9


def test_log_odds_greedy_path_for_crowds():
    """Above 8 people the greedy search still separates clear groups and never scores below all-alone."""
    A, labels = blocks([4, 3, 3, 2, 1], noise=0.1, seed=4)
    found = log_odds(A, 0.5)
    assert same_partition(found, labels)
    W = logit(A) - logit(0.5)
    np.fill_diagonal(W, 0)
    assert (W * (found[:, None] == found[None])).sum() >= 0


def test_dominant_sets_coherence_does_not_depend_on_group_size():
    """A pair and a group of five with the same affinity pass the same threshold."""
    A, labels = blocks([2, 5], inside=0.6, outside=0.02, noise=0.0)
    assert same_partition(dominant_sets(A, 0.55), labels)
    assert len(set(dominant_sets(A, 0.65))) == 7


def test_cluster_groups_returns_a_partition_of_ids():
    """cluster_groups maps labels back to person ids."""
    A, _ = blocks([2, 1])
    assert cluster_groups(("a", "b", "c"), A) == (("a", "b"), ("c",))


def test_unknown_clusterer_is_named():
    """An unknown method lists the known ones."""
    with pytest.raises(ValueError, match="dominant-sets"):
        cluster(np.zeros((2, 2)), "kmeans")
