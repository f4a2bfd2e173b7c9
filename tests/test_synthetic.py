"""The synthetic scene generator: realistic F-formations, smooth over time, seeded."""

from __future__ import annotations

import numpy as np
import pytest

from dante import SceneSimulator, SyntheticConfig, generate
from dante.frames import same_group_matrix, wrap_angle


@pytest.fixture(scope="module")
def scene():
    return generate(SyntheticConfig(people=40, frames=200, seed=5))


def test_same_seed_same_scene():
    """Two runs with one seed give identical frames; another seed does not."""
    a, b = (generate(SyntheticConfig(people=12, frames=20, seed=1)) for _ in range(2))
    c = generate(SyntheticConfig(people=12, frames=20, seed=2))
    assert all(np.array_equal(x.positions, y.positions) and x.groups == y.groups for x, y in zip(a.frames, b.frames))
    assert not np.array_equal(a.frames[-1].positions, c.frames[-1].positions)


def test_every_frame_is_labelled_and_keeps_everyone(scene):
    """Every frame has its truth and the same 40 people, in the same order, from first to last."""
    ids = scene.frames[0].ids
    assert len(set(ids)) == 40
    assert all(f.labelled and f.ids == ids for f in scene.frames)


def test_group_members_stand_close_and_face_the_o_space(scene):
    """Members are within a ring's diameter of each other and face their group's centre."""
    errors = []
    for f in scene.frames[::10]:
        for g in f.groups:
            if len(g) < 2:
                continue
            idx = [f.ids.index(p) for p in g]
            pts = f.positions[idx]
            span = np.linalg.norm(pts[:, None] - pts[None], axis=-1).max()
            assert span < 2 * (0.75 * 8 / (2 * np.pi)) + 0.6
            centre = pts.mean(0)
            towards = np.arctan2(*(centre - pts).T[::-1])
            errors.extend(np.abs(wrap_angle(f.angles[idx, 1] - towards)))
    assert np.median(errors) < 0.6


def test_nobody_stands_on_anybody(scene):
    """People standing still (two frames running) keep at least 30 cm apart."""
    for before, f in zip(scene.frames[::5], scene.frames[1::5]):
        standing = (np.linalg.norm(f.velocity, axis=1) < 0.05) & (np.linalg.norm(before.velocity, axis=1) < 0.05)
        pts = f.positions[standing]
        d = np.linalg.norm(pts[:, None] - pts[None], axis=-1) + np.eye(len(pts)) * 9
        assert d.min() > 0.3


def test_motion_is_smooth(scene):
    """Nobody moves faster than walking speed between frames (plus observation noise)."""
    for a, b in zip(scene.frames, scene.frames[1:]):
        step = np.linalg.norm(b.positions - a.positions, axis=1)
        assert step.max() < 1.1 * (b.time - a.time) + 6 * 0.04


def test_groups_form_and_dissolve(scene):
    """Group membership changes over time, with sizes from 2 up to 8 and people alone or walking."""
    sizes = {len(g) for f in scene.frames for g in f.groups}
    assert {1, 2, 3, 4}.issubset(sizes) and max(sizes) <= 8
    changes = sum(not np.array_equal(same_group_matrix(a.ids, a.groups), same_group_matrix(b.ids, b.groups))
                  for a, b in zip(scene.frames, scene.frames[1:]))
    assert changes > 10
    speeds = np.concatenate([np.linalg.norm(f.velocity, axis=1) for f in scene.frames])
    assert (speeds > 0.8).any()


def test_pair_formations_of_every_kind_occur():
    """Pairs come vis-a-vis, in an L and side by side."""
    sim = SceneSimulator(SyntheticConfig(people=60, seed=3))
    assert {f.kind for f in sim.formations} >= {"vis-a-vis", "L-shape", "side-by-side", "ring"}


def test_crowds_of_hundreds_work():
    """Three hundred people generate, most of them in groups (benchmarks/viewer_speed.py times large scenes)."""
    f = generate(SyntheticConfig(people=300, frames=3, seed=0)).frames[-1]
    grouped = sum(len(g) for g in f.truth if len(g) > 1)
    assert f.n == 300 and grouped > 150
    assert f.velocity is not None
    still = f.positions[np.linalg.norm(f.velocity, axis=1) < 0.05]
    d = np.linalg.norm(still[:, None] - still[None], axis=-1) + np.eye(len(still)) * 9
    assert len(still) > 100 and d.min() > 0.3


def test_spec_parsing_and_errors():
    """'synthetic:people=7,seed=3' sets fields; unknown keys name the valid ones."""
    c = SyntheticConfig.parse("synthetic:people=7,seed=3,fps=2.5")
    assert (c.people, c.seed, c.fps) == (7, 3, 2.5)
    with pytest.raises(ValueError, match="people"):
        SyntheticConfig.parse("synthetic:crowd=7")


def test_a_scene_too_big_for_memory_is_refused_in_one_line():
    """`synthetic:frames=1000000000` says how much memory it would take and how many frames fit."""
    from dante.errors import InputError

    with pytest.raises(InputError, match=r"1,000,000,000 frames of 24 people would take about .* GB.*ask for at most"):
        SyntheticConfig.parse("synthetic:frames=1000000000")
    assert SyntheticConfig.parse("synthetic:frames=50000").frames == 50000
