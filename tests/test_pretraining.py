"""What pretraining learns from: the budget `dante train --pretrain-*` sets."""

import pytest

from dante.data.loading import load_dataset
from dante.errors import InputError
from dante.learn.config import OTHER, SYNTHETIC, PretrainConfig
from dante.learn.model import DanteConfig
from dante.learn.pretraining import source_frames, split_source

HEAD = DanteConfig(angles=(0,))


def test_the_other_dataset_gives_at_most_the_budget_of_frames_taken_evenly():
    """--pretrain-frames 7 takes every k-th frame of the other dataset, no more than 7 of them."""
    other = load_dataset("synthetic:people=4,frames=30,seed=1")
    frames = source_frames(OTHER, load_dataset("synthetic:people=5,frames=10"), HEAD, other,
                           PretrainConfig(other_frames=7))
    keys = [f.key for f in other.labelled_frames]
    assert 0 < len(frames) <= 7 and [keys.index(f.key) for f in frames] == list(range(0, 30, 5))


def test_a_budget_of_zero_frames_takes_all_of_the_other_dataset():
    """--pretrain-frames 0: every labelled frame of the other dataset."""
    other = load_dataset("synthetic:people=4,frames=30,seed=1")
    frames = source_frames(OTHER, load_dataset("synthetic:people=5,frames=10"), HEAD, other,
                           PretrainConfig(other_frames=0))
    assert len(frames) == 30


def test_synthetic_pretraining_has_scenes_times_frames_and_validates_on_the_last_scene():
    """--pretrain-scenes 3 --pretrain-scene-frames 8: 24 frames of the data's typical crowd, the last 8 validate."""
    budget = PretrainConfig(scenes=3, scene_frames=8)
    frames = source_frames(SYNTHETIC, load_dataset("synthetic:people=5,frames=10"), HEAD, budget=budget)
    train, val = split_source(SYNTHETIC, frames, budget.scene_frames)
    assert len(frames) == 24 and all(f.n == 5 for f in frames) and (len(train), len(val)) == (16, 8)


def test_a_budget_below_its_least_value_names_the_option():
    """One synthetic scene cannot both train and stop early: the error names --pretrain-scenes."""
    with pytest.raises(InputError, match="--pretrain-scenes: expected at least 2, found 1"):
        PretrainConfig(scenes=1)


def test_the_budget_options_help_states_the_budgets_defaults():
    """`dante train --help` says the defaults PretrainConfig actually has, and names every budget field."""
    import argparse
    import re

    from app.cli import dante as cli
    from dante.learn.config import BUDGET_OPTIONS

    train = next(a for a in cli.build_parser()._actions if isinstance(a, argparse._SubParsersAction)).choices["train"]
    helps = {o: a.help for a in train._actions for o in a.option_strings}
    for name, (option, _) in BUDGET_OPTIONS.items():
        stated = re.search(r"default (\d+)", helps[option])
        assert stated and int(stated.group(1)) == getattr(PretrainConfig(), name), option


def test_dante_train_defaults_are_the_configs():
    """`dante train` with no options trains with TrainConfig's and CVConfig's own defaults."""
    from app.cli import dante as cli
    from dante.learn.config import CVConfig, TrainConfig

    args = cli.build_parser().parse_args(["train", "cocktail"])
    assert (args.epochs, args.patience, args.lr, args.batch_size) == (
        TrainConfig.epochs, TrainConfig.patience, TrainConfig.lr, TrainConfig.batch_size)
    assert (args.members, args.search, args.seed) == (CVConfig.members, CVConfig.search, CVConfig.seed)


def test_joint_training_learns_the_other_pairs_and_without_them_is_unchanged():
    """`joint` pairs change what one epoch learns; an empty joint set trains exactly as none does."""
    import torch

    from dante.learn.config import TrainConfig
    from dante.learn.training import PairSet, train_model

    own = PairSet.build(load_dataset("synthetic:people=5,frames=8,seed=2").frames, HEAD)
    other = PairSet.build(load_dataset("synthetic:people=9,frames=6,seed=3").frames, HEAD)
    cfg = TrainConfig(epochs=1, patience=1, batch_size=64)
    alone, empty, joint = (train_model(HEAD, own, None, cfg, joint=j).model.state_dict()
                           for j in (None, PairSet.build([], HEAD), other))
    assert all(torch.equal(alone[k], empty[k]) for k in alone)
    assert not all(torch.equal(alone[k], joint[k]) for k in alone)


def test_a_joint_start_gives_the_other_dataset_pairs_and_no_weights():
    """Pretrained.start(config, joint): the source frames' pairs for that network, built once; no init."""
    from dante.learn.config import JOINT, TrainConfig
    from dante.learn.pretraining import Pretrained

    frames = load_dataset("synthetic:people=4,frames=6,seed=1").labelled_frames
    pretrained = Pretrained({JOINT: frames}, TrainConfig(epochs=1), seed=0)
    start = pretrained.start(HEAD, JOINT)
    assert set(start) == {"joint"} and len(start["joint"]) == sum(f.n * (f.n - 1) for f in frames)
    assert pretrained.start(HEAD, JOINT)["joint"] is start["joint"] and pretrained.start(HEAD, "none") == {}


def head_only(dataset):
    """The dataset with its people's head angles alone (as Cocktail Party has)."""
    import dataclasses

    from dante.frames import Dataset

    frames = [dataclasses.replace(f, angles=f.angles[:, :1]) for f in dataset.frames]
    return Dataset("head-only", frames, sha256={"head-only": "x"}, angle_names=("head",))


def test_head_only_data_for_a_body_reading_network_is_refused_naming_the_option():
    """A two-angle network cannot learn from head-only data unless asked: the error names --pretrain-body-as-head."""
    other = head_only(load_dataset("synthetic:people=4,frames=6,seed=1"))
    with pytest.raises(InputError, match="--pretrain-body-as-head"):
        source_frames(OTHER, load_dataset("synthetic:people=5,frames=10"), DanteConfig(angles=(0, 1)), other)


def test_with_body_as_head_each_persons_body_angle_is_their_head_angle():
    """--pretrain-body-as-head gives the other dataset's frames a second angle equal to the first."""
    other = head_only(load_dataset("synthetic:people=4,frames=6,seed=1"))
    frames = source_frames(OTHER, load_dataset("synthetic:people=5,frames=10"), DanteConfig(angles=(0, 1)), other,
                           PretrainConfig(other_frames=0, body_as_head=True))
    assert len(frames) == 6 and all(f.angles.shape == (f.n, 2) for f in frames)
    assert all((f.angles[:, 1] == g.angles[:, 0]).all() for f, g in zip(frames, other.labelled_frames))
