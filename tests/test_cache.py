"""Annotations of whole layers kept on disk: read back exactly, never stale."""

from __future__ import annotations

import numpy as np

from annotators.cache import AnnotationCache
from annotators.human.store import CorrectionStore
from annotators.proximity import Proximity
from app.session import Workspace

from helpers import scene


def workspace(tmp_path, layer, data):
    return Workspace(data, {"Proximity": layer}, CorrectionStore(tmp_path / "c.sqlite", data),
                     model="Proximity", disk=AnnotationCache(tmp_path / "cache"))


def test_a_second_workspace_reads_the_layer_back_exactly(tmp_path):
    """The same layer on the same data: every group and affinity comes back from the file, none computed."""
    data = scene(7, 12, seed=1)
    first = workspace(tmp_path, Proximity(), data)
    first.warm("Proximity")
    assert len(list((tmp_path / "cache").glob("*.npz"))) == 1

    class Refuses(Proximity):
        def annotate(self, _frame):
            raise AssertionError("computed instead of read back")

    second = workspace(tmp_path, Refuses(), data)
    second.warm("Proximity")
    for f in data.frames:
        a, b = first.cache["Proximity"][f.key], second.cache["Proximity"][f.key]
        assert a.groups == b.groups and np.array_equal(a.affinities, b.affinities)


def test_another_model_or_other_data_is_another_file(tmp_path):
    """A change of the annotator's settings or of the data misses the cache instead of reading it."""
    data = scene(7, 12, seed=1)
    workspace(tmp_path, Proximity(), data).warm("Proximity")
    workspace(tmp_path, Proximity(scale=1.0), data).warm("Proximity")
    workspace(tmp_path, Proximity(), scene(7, 12, seed=2)).warm("Proximity")
    assert len(list((tmp_path / "cache").glob("*.npz"))) == 3


def test_switching_back_to_a_version_keeps_its_annotations(tmp_path):
    """Replacing a layer by a version seen before brings its annotations back without recomputing."""
    data = scene(7, 12, seed=1)
    ws = workspace(tmp_path, Proximity(), data)
    ws.disk = None
    ws.warm("Proximity")
    before = ws.cache["Proximity"]
    ws.replace_layer("Proximity", Proximity(scale=1.0))
    assert ws.cache["Proximity"] == {}
    ws.replace_layer("Proximity", Proximity())
    assert ws.cache["Proximity"] is before and len(before) == 12
