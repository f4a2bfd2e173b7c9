"""The network and its learning: geometry of pairs, the DANTE model, training, the nested
cross-validation and its selections, checkpoints, clustering and temporal context."""

from typing import TYPE_CHECKING

from dante.lazy import lazy_exports

if TYPE_CHECKING:  # the lazy exports as types for mypy; nothing is imported when the package loads
    from dante.learn.checkpoint import DanteModel, ModelFamily
    from dante.learn.clustering import CLUSTERERS, cluster_groups
    from dante.learn.config import CVConfig, TrainConfig
    from dante.learn.crossval import cross_validate
    from dante.learn.folds import fold_split
    from dante.learn.model import Dante, DanteConfig
    from dante.learn.predict import predict_frames, stream_predictions
    from dante.learn.training import train_model

_WHERE = {
    "Dante": "model", "DanteConfig": "model",
    "TrainConfig": "config", "train_model": "training",
    "CVConfig": "config", "cross_validate": "crossval",
    "DanteModel": "checkpoint", "ModelFamily": "checkpoint",
    "cluster_groups": "clustering", "CLUSTERERS": "clustering",
    "fold_split": "folds",
    "predict_frames": "predict", "stream_predictions": "predict",
}
__getattr__ = lazy_exports(__name__, _WHERE)
__all__ = sorted(_WHERE)
