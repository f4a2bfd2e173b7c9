"""DANTE: deep affinity network for clustering conversational interactants (no UI code here)."""

from .csv_format import load_csv, write_csv
from .dante_format import load_dante_folder, write_features, write_group_names
from .errors import DataFormatError, DatasetUnavailableError, DataWarning
from .frames import Dataset, Frame, Groups
from .loading import load_dataset
from .synthetic import SceneSimulator, SyntheticConfig, generate

__all__ = [
    "DataFormatError", "DataWarning", "Dataset", "DatasetUnavailableError", "Frame", "Groups",
    "SceneSimulator", "SyntheticConfig", "generate", "load_csv", "load_dante_folder", "load_dataset",
    "write_csv", "write_features", "write_group_names",
]
