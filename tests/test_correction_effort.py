"""The simulated annotator of benchmarks/correction_effort.py on real data."""

import sys
from pathlib import Path

import pytest

from conftest import needs_data

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

pytestmark = [pytest.mark.slow, needs_data]


def test_assisted_correction_of_cocktail_needs_fewer_edits_than_frame_by_frame(tmp_path):
    """Both modes end with every frame's saved labels equal to the truth, one log entry per action; carrying
    corrections forward saves edits."""
    from correction_effort import annotate

    frame = annotate("cocktail", tmp_path / "frame.json", "frame", log=lambda m: None)
    assisted = annotate("cocktail", tmp_path / "assisted.json", "assisted", log=lambda m: None)
    assert frame["frames"] == assisted["frames"] == 320
    assert assisted["edits"] < frame["edits"]
    assert assisted["log_entries"] == assisted["edits"] + assisted["accepts"]
    assert assisted["carried_right"] > 50
