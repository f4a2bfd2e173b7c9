"""Large synthetic scenes are generated once and read back from the user's cache, exactly."""

import numpy as np

from dante.data import synthetic, synthetic_cache
from dante.data.synthetic import SyntheticConfig, generate

CONFIG = SyntheticConfig(people=7, frames=40, seed=5)


def same_frames(a, b):
    return all(f.key == g.key and f.time == g.time and f.ids == g.ids and f.groups == g.groups
               and np.array_equal(f.positions, g.positions) and np.array_equal(f.angles, g.angles)
               and np.array_equal(f.velocity, g.velocity) for f, g in zip(a.frames, b.frames))


def test_a_cached_scene_reads_back_as_generated(tmp_path, monkeypatch):
    """The second load reads the file, not the simulation, and gives the same frames and digest."""
    monkeypatch.setattr(synthetic_cache, "CACHE_FROM", 100)
    first = synthetic_cache.synthetic_dataset(CONFIG, folder=tmp_path, progress=False)
    monkeypatch.setattr(synthetic, "SceneSimulator", None)  # a second simulation would fail
    again = synthetic_cache.synthetic_dataset(CONFIG, folder=tmp_path, progress=False)
    assert len(again) == 40 and same_frames(again, first) and again.digest() == first.digest()


def test_the_cache_holds_what_the_simulation_gives(tmp_path, monkeypatch):
    """A scene read from the cache equals `generate` frame for frame."""
    monkeypatch.setattr(synthetic_cache, "CACHE_FROM", 100)
    synthetic_cache.synthetic_dataset(CONFIG, folder=tmp_path, progress=False)
    cached = synthetic_cache.read_scene(synthetic_cache.cache_path(CONFIG, tmp_path), CONFIG, "synthetic")
    assert same_frames(cached, generate(CONFIG)) and cached.digest() == generate(CONFIG).digest()


def test_a_damaged_cache_file_is_generated_again(tmp_path, monkeypatch):
    """A cut-short file is not an error: the scene is simulated again and the file rewritten."""
    monkeypatch.setattr(synthetic_cache, "CACHE_FROM", 100)
    path = synthetic_cache.cache_path(CONFIG, tmp_path)
    path.parent.mkdir(parents=True)
    path.write_bytes(b"PK\x03\x04 cut short")
    dataset = synthetic_cache.synthetic_dataset(CONFIG, folder=tmp_path, progress=False)
    assert same_frames(dataset, generate(CONFIG)) and path.stat().st_size > 1000


def test_small_scenes_and_other_settings_are_not_read_from_a_file(tmp_path):
    """Below CACHE_FROM person-frames nothing is written; another seed is another file."""
    synthetic_cache.synthetic_dataset(CONFIG, folder=tmp_path, progress=False)
    assert not (tmp_path / "synthetic").exists()
    other = SyntheticConfig(people=7, frames=40, seed=6)
    assert synthetic_cache.cache_path(other, tmp_path) != synthetic_cache.cache_path(CONFIG, tmp_path)


def test_the_frames_digest_is_kept_until_a_frame_changes():
    """Asked twice, the same digest; another frame in the list (even with the same key), another digest."""
    scene = generate(SyntheticConfig(people=4, frames=6, seed=1))
    first = scene.frames_digest()
    assert scene.frames_digest() == first
    moved = scene.frames[2]
    scene.frames[2] = type(moved)(moved.key, moved.time, moved.ids, moved.positions + 0.01, moved.angles, moved.groups)
    assert scene.frames_digest() != first
    scene.frames[2] = moved
    assert scene.frames_digest() == first


def test_person_ids_come_in_the_order_they_first_appear():
    """Person ids over frames of different people: each once, first appearance first."""
    scene = generate(SyntheticConfig(people=3, frames=2, seed=1))
    a, b = scene.frames
    scene.frames = [a.subset([2, 0]), b, a.subset([1])]
    assert scene.person_ids() == (a.ids[2], a.ids[0], a.ids[1])
