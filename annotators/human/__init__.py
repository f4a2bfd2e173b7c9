"""The labels people make: the corrections store, edits on a partition, suggestions, group tracks over
time, exports and retraining from the labels."""

from dante.lazy import lazy_exports

_WHERE = {
    "ProjectLabels": "store", "default_annotations_path": "store",
    "new_group": "edits", "join_group": "edits", "make_alone": "edits", "fewest_edits": "edits",
    "Suggester": "suggestions",
    "track": "tracks", "GroupTracks": "tracks",
    "export_text": "export", "export_file": "export",
    "retrain": "retraining", "Versions": "retraining",
}
__getattr__ = lazy_exports(__name__, _WHERE)
__all__ = sorted(_WHERE)
