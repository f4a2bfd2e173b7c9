"""The names people see, in one place: the model layer, the methods compared and their titles, and the
other layers of the page."""

from __future__ import annotations

MODEL = "DANTE"  # the model layer: in the page, `dante render --layer`, the suggestions and retraining
TITLES = {"dante": MODEL, "dante-nocontext": "DANTE-NoContext", "gcff": "GCFF", "ds-heuristic": "DS heuristic"}
METHODS = tuple(TITLES)  # `dante evaluate --method` and `dante compare --methods`
BASELINES = ("gcff", "ds-heuristic")  # tuned per fold, annotators/baselines.py
GROUND_TRUTH = "Ground truth"
PROXIMITY = "Proximity"
