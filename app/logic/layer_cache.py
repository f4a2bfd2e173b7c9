"""The layers a viewer's tabs share, without viser (LayerCache): the data, each layer's annotator and
its annotations of frames, kept by the annotator's digest so a model version seen before comes back
with them, warmed over every frame in the background. Its neighbours over the same caches:
group_colours.py, uncertainty.py, team_layers.py; workspace.py puts them together with the labels,
the suggestions and the actions.
"""

from __future__ import annotations

import threading

from annotators.base import Annotation, Annotator
from annotators.cache import AnnotationCache
from annotators.human.labels import ProjectLabels
from app.logic.deferred import small
from dante.frames import Dataset, Frame

SUGGESTED = "Suggested"  # reviewed, else carried, else the frame's own, else the model's labels
LABELS = "Labels"  # reviewed, else the frame's own, else carried labels: what layers are scored against
FRAME_INLINE_PEOPLE = 1000  # frames of up to this many people are annotated inside a handler (DANTE ~0.3 s
# here); a larger frame is drawn at once and its model's answer follows from the tab's background worker


class LayerCache:
    """One dataset's layers and their annotations of its frames."""

    def __init__(self, dataset: Dataset, layers: dict[str, Annotator], store: ProjectLabels, model: str,
                 disk: AnnotationCache | None = None):
        self.dataset, self.layers, self.store = dataset, dict(layers), store
        self.disk = disk  # annotations of whole layers kept between launches (annotators/cache.py)
        self.progress: dict[str, tuple[int, int]] = {}  # layer -> (frames annotated, frames) while warming
        self.model = model if model in layers else None
        # Locks are taken in one order: a tab's, its Session's, the store's (ProjectLabels.writing), then
        # this one or the suggester's, which are leaves (nothing else is taken under them, and nothing
        # slow runs under them). Listeners run on a thread of their own (`changed`), never under an action's locks.
        self.lock = threading.RLock()
        self._by_digest: dict[str, dict[str, Annotation | None]] = {}  # annotations of every version seen
        self._warmed: set[int] = set()  # caches (by id) that hold every frame as warm() annotates them
        self.cache: dict[str, dict[str, Annotation | None]] = {name: self._cache_for(a) for name, a in layers.items()}
        self.inline = small(dataset)  # answers about every frame at once (else in the background: deferred.py)
        self.page_drew = threading.Event()  # a page drew its first frame (ViewerApp.hear_page): work over
        # every frame may start

    def layer_names(self) -> list[str]:
        return [SUGGESTED, LABELS] + list(self.layers)

    def annotation(self, layer: str, frame: Frame, compute: bool = True) -> Annotation | None:
        """A method layer's annotation of a frame (computed once; `compute` False: only if it is known
        already, so that whole-dataset views never wait for a model)."""
        with self.lock:
            annotator, cache = self.layers[layer], self.cache[layer]  # read together: a layer may be swapped
        if not compute and not annotator.live:
            return cache.get(frame.key)
        return self._annotate(annotator, cache, frame)

    def annotation_by(self, annotator: Annotator, frame: Frame) -> Annotation | None:
        """An annotator's annotation of a frame, whether or not it is a layer now, kept by its digest
        (the model layer's network under its adopted calibrations: annotators/human/online.py)."""
        return self._annotate(annotator, self._cache_for(annotator), frame)

    @staticmethod
    def _annotate(annotator: Annotator, cache: dict[str, Annotation | None], frame: Frame) -> Annotation | None:
        if annotator.live:  # another annotator's labels, still changing
            return annotator.annotate(frame)
        if frame.key not in cache:
            cache[frame.key] = annotator.annotate(frame)
        return cache[frame.key]

    def model_annotation(self, frame: Frame, compute: bool = True) -> Annotation | None:
        return self.annotation(self.model, frame, compute) if self.model else None

    @staticmethod
    def waits_for(frame: Frame) -> bool:
        """Whether a handler may run the models on this frame (a crowd beyond FRAME_INLINE_PEOPLE takes
        seconds: the page draws it first and a tab's worker annotates it)."""
        return frame.n <= FRAME_INLINE_PEOPLE

    def known(self, layer: str, frame: Frame) -> bool:
        """Whether a layer's groups and affinities on a frame are at hand without running a model."""
        if layer == SUGGESTED:
            return (self.store.entry(frame.key) is not None or frame.groups is not None or self.model is None
                    or self.known(self.model, frame))
        if layer not in self.layers:  # the labels
            return True
        with self.lock:
            annotator, cache = self.layers[layer], self.cache[layer]
        return annotator.live or frame.key in cache

    def computing(self, layer: str, frame: Frame) -> bool:
        """Whether a layer's answer on a crowd too large for a handler is not at hand yet (a tab's worker
        computes it: app/page/viewer_page.py annotate_later)."""
        return not self.waits_for(frame) and not self.known(layer, frame)

    def _cache_for(self, annotator: Annotator) -> dict[str, Annotation | None]:
        digest = annotator.digest()
        return self._by_digest.setdefault(digest, {}) if digest else {}

    def warm(self, layer: str) -> None:
        """Annotate every frame with a layer: read back from disk where it was saved before, else
        computed (counting in `progress`) and saved."""
        annotator, cache = self.layers[layer], self.cache[layer]
        frames = self.dataset.frames
        sequence = annotator.whole_sequence
        if annotator.live or id(cache) in self._warmed or (
                not sequence and all(f.key in cache for f in frames)):
            return
        saved = self.disk.load(annotator, self.dataset) if self.disk is not None else None
        if saved is not None:
            cache.update(saved)
            self._warmed.add(id(cache))
            return
        # a layer whose whole-sequence answers differ from single frames (DANTE's temporal context)
        # replaces what was computed for the frames shown meanwhile
        missing = frames if sequence else [f for f in frames if f.key not in cache]
        done = [len(frames) - len(missing)]

        def each(key: str, annotation: Annotation | None) -> None:  # shown at once: playback reads it too
            cache[key] = annotation
            done[0] += 1
            self.progress[layer] = (done[0], len(frames))

        annotator.annotate_frames(self.dataset, missing, each)
        self._warmed.add(id(cache))
        if self.disk is not None:
            self.disk.save(annotator, self.dataset, {f.key: cache[f.key] for f in frames})
