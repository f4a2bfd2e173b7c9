"""The titles people see of the layers the rest of the code names: the model layer and the reference
layers (every method's own name and title are in annotators/methods.py)."""

from __future__ import annotations

MODEL = "DANTE"  # the model layer: in the page, `dante render --layer`, the suggestions and retraining
GROUND_TRUTH = "Ground truth"
PROXIMITY = "Proximity"
