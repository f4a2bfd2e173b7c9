"""DANTE: deep affinity network for clustering conversational interactants (no UI code here).

Core types here (frames, errors, provenance, metrics, resources); data formats in `dante.data`, the
network and its learning in `dante.learn`, live sources in `dante.live`.
"""

from dante.lazy import lazy_exports

_WHERE = {
    "Dataset": "frames", "Frame": "frames", "Groups": "frames",
    "DataFormatError": "errors", "DatasetUnavailableError": "errors", "DataWarning": "errors",
    "score": "metrics",
    "load_dataset": "data.loading", "load_csv": "data.csv_format", "write_csv": "data.csv_format",
    "load_dante_folder": "data.dante_format", "write_features": "data.dante_format",
    "write_group_names": "data.dante_format",
    "SceneSimulator": "data.synthetic", "SyntheticConfig": "data.synthetic", "generate": "data.synthetic",
}
__getattr__ = lazy_exports(__name__, _WHERE)
__all__ = sorted(_WHERE)
