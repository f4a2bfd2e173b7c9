"""The one prediction path: the groups and affinities of a dataset's frames from a family of
checkpoints, each frame by the model that annotates it (the fold model that never saw it, where asked),
each model's frames in time order so that its temporal context reads their neighbours. `dante predict`
and the viewer's model layer both call it."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from dante.frames import Dataset, Frame, Groups
from dante.learn.checkpoint import ModelFamily


def predict_frames(dataset: Dataset, frames: Sequence[Frame], family: ModelFamily, held_out: bool,
                   temporal: bool = True, causal: bool = False, progress: Callable[[int], None] = lambda done: None,
                   each: Callable[[str, Groups, np.ndarray], None] = lambda key, groups, A: None,
                   ) -> dict[str, tuple[Groups, np.ndarray]]:
    """Frame key -> (groups, (N, N) affinities) for `frames` of `dataset`; with `temporal`, the groups
    use the temporal context each model's validation chose (frame by frame without it; `causal`: from
    earlier frames only, as a live stream has them). `progress`
    hears the count of frames done, `each` every frame's answer as soon as it is final (frame by frame:
    at once; with temporal context: once its model's frames are done). A frame the model cannot read
    raises InputError before any work."""
    by_model: dict[int, list[Frame]] = {}
    for f in frames:
        model = family.model_for(f.key, held_out)
        model.check_frame(f)
        by_model.setdefault(id(model), []).append(f)
    out: dict[str, tuple[Groups, np.ndarray]] = {}
    for batch in by_model.values():
        model = family.model_for(batch[0].key, held_out)
        matrices = []
        for f in batch:
            A = model.affinity_matrix(f)
            matrices.append(A)
            if not temporal:
                out[f.key] = (model.groups(f, A), A)
                each(f.key, *out[f.key])
            progress(len(out) if not temporal else len(out) + len(matrices))
        if temporal:
            order = [dataset.index_of(f.key) for f in batch]
            for f, A, g in zip(batch, matrices, model.sequence_groups(batch, matrices, order, causal)):
                out[f.key] = (g, A)
                each(f.key, g, A)
    return out
