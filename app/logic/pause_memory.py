"""What a person's automatic pauses found, kept per project and annotator: a reload or a restart of the
viewer goes on with the page's judgement of whether pausing for a model pays (app/logic/playback.py
model_pauses_pay) instead of starting over.

One small JSON file per project and annotator in the user's data folder (never in the project, which
holds labels and actions only), written atomically after each change: for each model ("model": DANTE,
"change": the transition model), whether each recent pause's frame was fixed, and the pauses whose
frames nobody has reviewed yet. It is a memory, not a record: a file that cannot be read or written
costs the page its judgement, nothing else.
"""

from __future__ import annotations

import json
from pathlib import Path

from dante.data.fileio import atomic_write_text
from dante.frames import Groups, as_groups

Verdicts = dict[str, list[bool]]  # model -> per pause, oldest first: was its frame fixed?
Waiting = list[tuple[int, Groups, str]]  # pauses not judged yet: frame index, what it showed, which model
KEPT = 100  # verdicts kept per model (the page reads the last MODEL_WINDOW)


class PauseMemory:
    def __init__(self, path: Path | None):
        self.path = path  # None: nothing kept (a project in memory, a benchmark, a test)

    @classmethod
    def of(cls, project: Path | None, annotator: str) -> PauseMemory:
        """The memory of `annotator`'s pauses on the project at `project` (None: none kept)."""
        if project is None:
            return cls(None)
        from dante.resources import keyed_user_file

        return cls(keyed_user_file("pauses", f"{Path(project).resolve()}\0{annotator}", ".json"))

    def load(self, models: tuple[str, ...]) -> tuple[Verdicts, Waiting]:
        verdicts: Verdicts = {m: [] for m in models}
        if self.path is None:
            return verdicts, []
        try:
            saved = json.loads(self.path.read_text())
            for model in models:
                verdicts[model] = [bool(v) for v in saved["verdicts"].get(model, [])][-KEPT:]
            waiting = [(int(i), as_groups(g) or (), str(m)) for i, g, m in saved["waiting"] if m in verdicts]
        except (OSError, ValueError, KeyError, TypeError):
            return {m: [] for m in models}, []
        return verdicts, waiting

    def save(self, verdicts: Verdicts, waiting: Waiting) -> None:
        if self.path is None:
            return
        text = json.dumps({"verdicts": {m: v[-KEPT:] for m, v in verdicts.items()},
                           "waiting": [[i, [list(g) for g in groups], m] for i, groups, m in waiting]})
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_text(self.path, text)
        except OSError:
            pass  # kept in the tab until the next change tries again
