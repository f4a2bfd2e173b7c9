"""Data formats and loading: the DANTE text layout, CSV, recordings, Kinect offline JSON, the dataset
registry, plausibility checks and the synthetic scene generator."""

from typing import TYPE_CHECKING

from dante.lazy import lazy_exports

if TYPE_CHECKING:  # the lazy exports as types for mypy; nothing is imported when the package loads
    from dante.data.csv_format import load_csv, write_csv
    from dante.data.dante_format import load_dante_folder, write_features, write_group_names
    from dante.data.kinect_body import FloorFrame, load_offline_json
    from dante.data.loading import describe_sources, load_dataset
    from dante.data.recording import Recorder, load_recording
    from dante.data.registry import fetch, registered
    from dante.data.synthetic import SceneSimulator, SyntheticConfig, generate

_WHERE = {
    "load_dataset": "loading", "describe_sources": "loading",
    "load_dante_folder": "dante_format", "write_features": "dante_format", "write_group_names": "dante_format",
    "load_csv": "csv_format", "write_csv": "csv_format",
    "load_recording": "recording", "Recorder": "recording",
    "load_offline_json": "kinect_body", "FloorFrame": "kinect_body",
    "SyntheticConfig": "synthetic", "SceneSimulator": "synthetic", "generate": "synthetic",
    "fetch": "registry", "registered": "registry",
}
__getattr__ = lazy_exports(__name__, _WHERE)
__all__ = sorted(_WHERE)
