"""The network and its learning: geometry of pairs, the DANTE model, training, the nested
cross-validation and its selections, checkpoints, clustering and temporal context."""

from dante.lazy import lazy_exports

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
