"""The labels people make: the corrections store, edits on a partition, suggestions, group tracks over
time, exports and retraining from the labels."""

from typing import TYPE_CHECKING

from dante.lazy import lazy_exports

if TYPE_CHECKING:  # the lazy exports as types for mypy; nothing is imported when the package loads
    from annotators.human.edits import fewest_edits, join_group, make_alone, new_group
    from annotators.human.export import export_file, export_text
    from annotators.human.labels import ProjectLabels
    from annotators.human.retraining import Versions, retrain
    from annotators.human.sqlite_file import default_annotations_path
    from annotators.human.suggestions import Suggester
    from annotators.human.tracks import GroupTracks, track

_WHERE = {
    "ProjectLabels": "labels", "default_annotations_path": "sqlite_file",
    "new_group": "edits", "join_group": "edits", "make_alone": "edits", "fewest_edits": "edits",
    "Suggester": "suggestions",
    "track": "tracks", "GroupTracks": "tracks",
    "export_text": "export", "export_file": "export",
    "retrain": "retraining", "Versions": "retraining",
}
__getattr__ = lazy_exports(__name__, _WHERE)
__all__ = sorted(_WHERE)
