"""DANTE: deep affinity network for clustering conversational interactants (no UI code here).

Core types here (frames, errors, provenance, metrics, resources); data formats in `dante.data`, the
network and its learning in `dante.learn`, live sources in `dante.live`.
"""

from typing import TYPE_CHECKING

from dante.lazy import lazy_exports

if TYPE_CHECKING:  # the lazy exports as types for mypy; nothing is imported when the package loads
    from dante.data.csv_format import load_csv, write_csv
    from dante.data.dante_format import load_dante_folder, write_features, write_group_names
    from dante.data.loading import load_dataset
    from dante.data.synthetic import SceneSimulator, SyntheticConfig, generate
    from dante.errors import DataFormatError, DatasetUnavailableError, DataWarning
    from dante.frames import Dataset, Frame, Groups
    from dante.metrics import score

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
