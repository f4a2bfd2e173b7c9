"""Annotations of whole layers kept on disk: read back exactly, never stale."""

from __future__ import annotations

import numpy as np
import pytest

from annotators.cache import AnnotationCache
from annotators.human.labels import ProjectLabels
from annotators.proximity import Proximity
from app.logic.workspace import Workspace

from helpers import scene


def workspace(tmp_path, layer, data):
    return Workspace(data, {"Proximity": layer}, ProjectLabels(tmp_path / "c.sqlite", data),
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


@pytest.mark.filterwarnings("ignore::dante.errors.DataWarning")  # centimetres read as such on purpose
def test_the_same_file_loaded_another_way_is_never_read_stale(tmp_path):
    """One CSV read in metres, then in centimetres, then in degrees, then with a robot added, then with
    the checks off: each load misses the others' cache and its annotations equal freshly computed ones
    (the cache was keyed by the file's bytes, so the second launch read the first one's groups)."""
    from dante.data.csv_format import write_csv
    from dante.data.loading import load_dataset
    from dante.live.agents import Agent, add_agents

    path = tmp_path / "scene.csv"
    write_csv(path, scene(7, 12, seed=1).frames, ("head",))
    loads = {"metres": load_dataset(str(path)), "cm": load_dataset(str(path), units="cm", checks=False),
             "deg": load_dataset(str(path), angle_units="deg", checks=False)}
    robot = load_dataset(str(path))
    robot.frames = [add_agents(f, [Agent("robot", 0.5, 0.5, 0.0)]) for f in robot.frames]
    loads["robot"] = robot
    assert len({d.digest() for d in loads.values()}) == 1  # one file: its bytes cannot tell the loads apart
    for name, data in loads.items():
        ws = workspace(tmp_path / name, Proximity(), data)
        ws.disk = AnnotationCache(tmp_path / "cache")  # one cache for every load
        ws.warm("Proximity")
        for f in data.frames:
            fresh = Proximity().annotate(f)
            assert ws.cache["Proximity"][f.key].groups == fresh.groups, name
    assert len(list((tmp_path / "cache").glob("*.npz"))) == 4


def test_a_whole_sequence_layer_replaces_the_frames_shown_before_its_warm_up(tmp_path):
    """DANTE's layer with temporal context: a frame annotated alone while the page opened is replaced by its
    whole-sequence answer once the layer warms (else the first frame kept frame-by-frame groups)."""
    from annotators.base import Annotation

    data = scene(5, 6, seed=1)

    class Sequence(Proximity):
        whole_sequence = True

        def annotate_frames(self, _dataset, frames, each):
            for f in frames:
                each(f.key, Annotation(((f.ids),)))  # everyone together: what the sequence says

    ws = workspace(tmp_path, Sequence(), data)
    ws.disk = None
    alone = ws.annotation("Proximity", data.frames[0]).groups
    ws.warm("Proximity")
    assert ws.annotation("Proximity", data.frames[0]).groups == (data.frames[0].ids,) != alone


def test_the_dante_layer_uses_the_temporal_context_validation_chose(monkeypatch):
    """The viewer's DANTE layer annotates a dataset through stream_predictions with temporal context (the
    variant RESULTS.md reports), its single frames frame by frame, and caches the two apart."""
    import annotators.dante_model as dante_model
    from annotators.dante_model import dante_annotator

    data = scene(5, 4, seed=1)
    seen = []

    def predict(*_args, temporal, **_kwargs):
        seen.append(temporal)
        return iter(())

    monkeypatch.setattr(dante_model, "stream_predictions", predict)
    layer = dante_annotator(data)
    layer.annotate_frames(data, data.frames, lambda key, a: None)
    assert seen == [True] and layer.whole_sequence and "temporal" in layer.digest()
    assert dante_annotator(data, temporal=False).digest() != layer.digest()
