"""The one prediction path: the groups and affinities of a dataset's frames from a family of
checkpoints, each frame by the model that annotates it (the fold model that never saw it, where asked),
each model's frames in time order so that its temporal context reads their neighbours. `dante predict`
and the viewer's model layer both call it.

Answers stream: a model's frames are scored in chunks of CHUNK frames, each chunk with its temporal
window of neighbours on either side, so memory holds a chunk's matrices however long the recording is,
and every frame's groups are those the whole sequence at once would give (the runs are the sequence's).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence

import numpy as np

from dante.frames import Dataset, Frame, Groups
from dante.learn.checkpoint import DanteModel, ModelFamily
from dante.learn.temporal import sequence_runs, smoothed_groups

CHUNK = 256  # frames scored at once per model (their matrices and their windows' are what memory holds)


def stream_predictions(dataset: Dataset, frames: Sequence[Frame], family: ModelFamily, held_out: bool,
                       temporal: bool = True, causal: bool = False,
                       ) -> Iterator[tuple[Frame, Groups, np.ndarray]]:
    """(frame, groups, (N, N) affinities) for `frames` of `dataset`, model by model in their frames'
    order; with `temporal`, the groups use the temporal context each model's validation chose (frame by
    frame without it; `causal`: from earlier frames only, as a live stream has them). A frame the model
    cannot read raises InputError before any work."""
    by_model: dict[int, list[Frame]] = {}
    for f in frames:
        model = family.model_for(f.key, held_out)
        model.check_frame(f)
        by_model.setdefault(id(model), []).append(f)
    for batch in by_model.values():
        yield from _model_stream(dataset, batch, family.model_for(batch[0].key, held_out), temporal, causal)


def _model_stream(dataset: Dataset, batch: list[Frame], model: DanteModel, temporal: bool,
                  causal: bool) -> Iterator[tuple[Frame, Groups, np.ndarray]]:
    if not temporal:
        for f in batch:
            A = model.affinity_matrix(f)
            yield f, model.groups(f, A), A
        return
    s = model.sequence_selection
    runs = sequence_runs(batch, [dataset.index_of(f.key) for f in batch])
    margin = s.temporal.window
    matrices: dict[int, np.ndarray] = {}  # index in batch -> affinities, for the chunk and its margins
    for lo in range(0, len(batch), CHUNK):
        hi = min(len(batch), lo + CHUNK)
        a, b = max(0, lo - margin), min(len(batch), hi + (0 if causal else margin))
        for k in range(a, b):
            if k not in matrices:
                matrices[k] = model.affinity_matrix(batch[k])
        for k in [k for k in matrices if k < a]:
            del matrices[k]
        groups = smoothed_groups(batch[a:b], [matrices[k] for k in range(a, b)], s.temporal, s.method,
                                 s.threshold, runs[a:b], causal=causal)
        for k in range(lo, hi):
            yield batch[k], groups[k - a], matrices[k]


def predict_frames(dataset: Dataset, frames: Sequence[Frame], family: ModelFamily, held_out: bool,
                   temporal: bool = True, causal: bool = False) -> dict[str, tuple[Groups, np.ndarray]]:
    """Frame key -> (groups, (N, N) affinities) of `stream_predictions`, all kept in memory."""
    return {f.key: (groups, A) for f, groups, A in stream_predictions(dataset, frames, family, held_out, temporal,
                                                                       causal)}
