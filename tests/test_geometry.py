"""Canonical pair frames."""

import numpy as np

from dante.learn.geometry import mirror_signs, ordered_pairs, pair_features


def rotate(points, angle):
    c, s = np.cos(angle), np.sin(angle)
    return points @ np.array([[c, s], [-s, c]])


def scene(n=5, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(-3, 3, (n, 2)), rng.uniform(-np.pi, np.pi, (n, 2)), rng.normal(0, 1, (n, 2))


def test_pair_frame_puts_i_and_j_on_the_x_axis():
    """i sits at (-d/2, 0) and j at (d/2, 0), persons ordered i, j, then the others."""
    pos, ang, _ = scene()
    f = pair_features(pos, ang)
    i, j = ordered_pairs(5)
    d = np.linalg.norm(pos[j] - pos[i], axis=1)
    assert np.allclose(f[:, 0, 0], -d / 2, atol=1e-5) and np.allclose(f[:, 1, 0], d / 2, atol=1e-5)
    assert np.allclose(f[:, :2, 1], 0, atol=1e-5)
    assert f.shape == (20, 5, 2 + 4)


def test_features_do_not_change_when_the_world_moves():
    """Rotating and translating the world (positions, angles, velocities) leaves features unchanged."""
    pos, ang, vel = scene(seed=1)
    a = pair_features(pos, ang, vel)
    b = pair_features(rotate(pos, 0.7) + [5, -2], ang + 0.7, rotate(vel, 0.7))
    assert np.allclose(a, b, atol=1e-5)


def test_vectorised_matches_one_pair_at_a_time():
    """The batched features equal a direct per-pair computation."""
    pos, ang, _ = scene(seed=2)
    f = pair_features(pos, ang[:, :1])
    for p, (i, j) in enumerate(zip(*ordered_pairs(5))):
        phi = np.arctan2(*(pos[j] - pos[i])[::-1])
        order = [i, j] + [k for k in range(5) if k not in (i, j)]
        rel = rotate(pos[order] - (pos[i] + pos[j]) / 2, -phi)
        th = ang[order, 0] - phi
        assert np.allclose(f[p], np.c_[rel, np.cos(th), np.sin(th)], atol=1e-5)


def test_mirror_signs_give_the_reflected_world():
    """Features times mirror_signs equal the features of the world reflected in y (y -> -y, θ -> -θ)."""
    pos, ang, vel = scene(seed=3)
    features = pair_features(pos, ang, vel)
    assert np.allclose(features * mirror_signs(features.shape[-1]), pair_features(
        pos * [1, -1], -ang, vel * [1, -1]), atol=1e-5)


def test_small_frames():
    """N = 0 and 1 give no pairs; N = 2 gives two pairs with no context."""
    assert pair_features(np.zeros((1, 2)), np.zeros((1, 1))).shape == (0, 1, 4)
    assert pair_features(np.array([[0, 0], [1, 0.0]]), np.zeros((2, 1))).shape == (2, 2, 4)


def test_nearest_context_is_each_midpoints_nearest_others():
    """The k-d tree's context of each pair is the k people nearest its midpoint, i and j left out, nearest first."""
    import dante.learn.geometry as geometry

    rng = np.random.default_rng(4)
    positions = rng.uniform(0, 20, (60, 2))
    pairs = geometry.ordered_pairs(60)
    order = geometry.nearest_context(positions, pairs, 16)
    for row in rng.choice(len(pairs[0]), 50, replace=False):
        i, j = pairs[0][row], pairs[1][row]
        d = np.linalg.norm(positions - (positions[i] + positions[j]) / 2, axis=1)
        expected = [k for k in np.argsort(d) if k not in (i, j)][:16]
        assert order[row].tolist() == [i, j, *expected]


def test_near_pairs_are_the_ordered_pairs_closer_than_the_radius():
    """Every ordered pair closer than the radius, none further, i-major as ordered_pairs gives them."""
    import dante.learn.geometry as geometry

    positions = np.random.default_rng(5).uniform(0, 10, (80, 2))
    d = np.linalg.norm(positions[:, None] - positions[None], axis=-1)
    i, j = geometry.near_pairs(positions, 2.0)
    expected = np.nonzero((d < 2.0) & ~np.eye(80, dtype=bool))
    assert len(i) > 0 and np.array_equal(i, expected[0]) and np.array_equal(j, expected[1])

