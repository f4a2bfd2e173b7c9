"""Contiguous folds with validation next to the test fold."""

import numpy as np
import pytest

from dante.learn.folds import contiguous_folds, fold_split


def test_folds_are_contiguous_and_cover_everything():
    """5 blocks of consecutive frames, together all frames once."""
    folds = contiguous_folds(1143)
    assert np.array_equal(np.concatenate(folds), np.arange(1143))
    assert {len(f) for f in folds} <= {228, 229}


@pytest.mark.parametrize("fold", range(5))
def test_split_is_disjoint_and_complete(fold):
    """Train, validation and test never share a frame and cover all frames."""
    s = fold_split(320, fold)
    together = np.concatenate([s.train, s.val, s.test])
    assert len(together) == len(set(together.tolist())) == 320


def test_validation_sits_beside_the_test_fold():
    """First fold: the next fold; last: the one before; middle: half a fold on each side."""
    assert np.array_equal(fold_split(320, 0).val, np.arange(64, 128))
    assert np.array_equal(fold_split(320, 4).val, np.arange(192, 256))
    middle = fold_split(320, 2)
    assert np.array_equal(middle.val, np.r_[96:128, 192:224])
    assert np.array_equal(middle.test, np.arange(128, 192))


def test_too_few_frames_is_an_error():
    """Fewer than two frames per fold cannot be split."""
    with pytest.raises(ValueError, match="at least 10 labelled frames"):
        contiguous_folds(7)
