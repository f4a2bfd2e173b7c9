"""Temporal context: windows within a sequence, no labels read, and the causal live variant."""

import numpy as np
import pytest

from dante.learn.clustering import cluster_groups
from dante.learn.temporal import NONE, CausalSmoother, Temporal, sequence_runs, smoothed_groups, window_mean

from helpers import scene as synthetic


@pytest.fixture(scope="module")
def scene():
    return synthetic(8, 12, seed=3).frames


def noisy_affinities(frames, seed=0):
    """Affinities near the truth (0.8 / 0.2) with noise that flips some pairs in some frames."""
    rng = np.random.default_rng(seed)
    out = []
    for f in frames:
        same = np.array([[any(a in g and b in g for g in f.groups) for b in f.ids] for a in f.ids], float)
        A = np.clip(0.2 + 0.6 * same + rng.normal(0, 0.25, same.shape), 0, 1)
        A = (A + A.T) / 2
        np.fill_diagonal(A, 0)
        out.append(A)
    return out


def test_runs_break_at_gaps_in_order_and_in_time(scene):
    """A jump in the frames' places or a long pause starts a new run."""
    frames = scene[:6]
    assert list(sequence_runs(frames)) == [0] * 6
    assert list(sequence_runs(frames, order=[0, 1, 2, 7, 8, 9])) == [0, 0, 0, 1, 1, 1]
    late = [f if k < 4 else type(f)(f.key, f.time + 100, f.ids, f.positions, f.angles, f.groups)
            for k, f in enumerate(frames)]
    assert list(sequence_runs(late)) == [0, 0, 0, 0, 1, 1]


def test_window_mean_matches_people_by_id_and_stays_in_its_run(scene):
    """A person missing from a neighbour counts only the frames they are in; other runs are ignored."""
    frames = scene[:3]
    mats = [np.full((8, 8), v) for v in (0.0, 0.3, 0.9)]
    out = window_mean(frames, mats, np.array([0, 0, 1]), window=1)
    assert np.allclose(out[0], 0.15) and np.allclose(out[1], 0.15) and np.allclose(out[2], 0.9)
    fewer = frames[1].subset(range(1, 8))
    out = window_mean([frames[0], fewer], [mats[0], np.full((7, 7), 0.6)], np.zeros(2, int), window=1)
    assert np.allclose(out[0][0], 0.0) and np.allclose(out[0][1, 2], 0.3)


def test_temporal_groups_never_read_labels(scene):
    """The same frames with their labels removed give the same groups."""
    mats = noisy_affinities(scene)
    blind = [f.with_groups(None) for f in scene]
    for t in (Temporal("mean", 2), Temporal("vote", 3)):
        assert smoothed_groups(scene, mats, t, "log-odds", 0.5) == smoothed_groups(blind, mats, t, "log-odds", 0.5)


def test_vote_repairs_a_frame_whose_affinities_flip(scene):
    """One frame's flipped pair is outvoted by its neighbours."""
    frames = [scene[0]] * 5
    truth = frames[0].groups
    clean = noisy_affinities(frames[:1], seed=1)[0]
    bad = 1 - clean
    np.fill_diagonal(bad, 0)
    mats = [clean, clean, bad, clean, clean]
    assert cluster_groups(frames[2].ids, bad, "log-odds", 0.5) != truth
    assert smoothed_groups(frames, mats, Temporal("vote", 2), "log-odds", 0.5)[2] == truth
    assert smoothed_groups(frames, mats, NONE, "log-odds", 0.5)[2] != truth


def test_causal_smoother_reads_only_past_frames(scene):
    """Live smoothing of frame k equals the offline causal window ending at k, and ignores the future."""
    mats = noisy_affinities(scene, seed=2)
    t = Temporal("vote", 2)
    offline = smoothed_groups(scene, mats, t, "log-odds", 0.5, causal=True)
    live = CausalSmoother(t, "log-odds", 0.5)
    assert [live.groups(f, A) for f, A in zip(scene, mats)] == offline
    shortened = smoothed_groups(scene[:5], mats[:5], t, "log-odds", 0.5, causal=True)
    assert shortened == offline[:5]


def test_a_window_needs_a_size():
    """'none' has no window and the others need one."""
    with pytest.raises(ValueError, match="window"):
        Temporal("vote", 0)
    with pytest.raises(ValueError, match="unknown temporal variant"):
        Temporal("median", 2)
