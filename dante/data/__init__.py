"""Data formats and loading: the DANTE text layout, CSV, recordings, Kinect offline JSON, the dataset
registry, plausibility checks and the synthetic scene generator."""

from dante.lazy import lazy_exports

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
