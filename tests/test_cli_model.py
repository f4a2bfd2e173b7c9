"""`dante train`, `evaluate` and `predict` through the console script, on a small synthetic scene."""

import json
import shutil
import subprocess

import numpy as np
import pytest

from dante.data.dante_format import read_group_names
from dante.data.loading import load_dataset
from dante.learn.checkpoint import DanteModel
from dante.learn.config import CVConfig, PretrainConfig, TrainConfig
from dante.learn.crossval import reusable
from dante.learn.model import DanteConfig
from dante.provenance import DatasetRef
from dante.resources import checkpoint_dir

from conftest import needs_data, script

pytestmark = pytest.mark.slow  # trains networks

SCENE = "synthetic:people=6,frames=60,seed=4"


def dante(*args):
    out = subprocess.run([script("dante"), *args], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    return out


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    folder = tmp_path_factory.mktemp("run")
    dante("train", SCENE, "--out", str(folder), "--epochs", "3", "--patience", "2", "--members", "1",
          "--search", "none", "--quiet", "--threads", "1")
    return folder


def test_train_writes_five_folds_all_and_results(trained):
    """One checkpoint per fold, all.pt and a results table."""
    assert sorted(p.name for p in trained.glob("*.pt")) == ["all.pt"] + [f"fold{k}.pt" for k in range(5)]
    results = json.loads((trained / "results.json").read_text())
    assert len(results["folds"]) == 5 and 0 <= results["overall"]["T=1 f1"] <= 1


def test_results_name_the_machine_and_its_cpu_kernels(trained):
    """results.json records the machine and torch's CPU capability (other kernels give other weights)."""
    import torch

    results = json.loads((trained / "results.json").read_text())
    assert results["cpu_capability"] == torch.backends.cpu.get_cpu_capability() and "cores" in results["machine"]


def test_results_record_every_choice_with_its_evidence(trained):
    """Each fold of results.json names its network, members, refit and selections, with their scores."""
    fold = json.loads((trained / "results.json").read_text())["folds"][0]
    assert set(fold["choices"]) == {"architecture", "ensemble", "refit", "selection"}
    assert fold["members"] == 1 and fold["network"]["use_context"] is True
    assert fold["choices"]["selection"]["frame_val_f1"] >= 0


def test_resume_keeps_matching_folds_and_trains_the_missing_one(trained, tmp_path):
    """`dante train --resume` keeps fold checkpoints trained the same way and trains only what is missing."""
    folder = tmp_path / "run"
    shutil.copytree(trained, folder)
    (folder / "fold3.pt").unlink()
    report = json.loads(dante("train", SCENE, "--out", str(folder), "--epochs", "3", "--patience", "2",
                              "--members", "1", "--search", "none", "--quiet", "--threads", "1", "--resume",
                              "--json").stdout)
    assert report["resumed_folds"] == [0, 1, 2, 4] and (folder / "fold3.pt").exists()
    previous = json.loads((trained / "results.json").read_text())
    assert report["folds"][0]["T=1 f1"] == pytest.approx(previous["folds"][0]["T=1 f1"])


def test_the_cross_dataset_table_runs_on_a_tiny_case(trained, tmp_path):
    """benchmarks/cross_dataset.py scores a model on data it never saw: per target, the mean and spread over
    five folds, frame by frame and with temporal context; on a local Dask cluster, the same table."""
    import sys

    from conftest import REPO

    out = tmp_path / "cross.json"
    run = subprocess.run([sys.executable, str(REPO / "benchmarks" / "cross_dataset.py"), "--models",
                          f"synthetic={trained}", "--targets", "synthetic:people=5,frames=30,seed=4",
                          "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    row = json.loads(out.read_text())["rows"][0]
    assert row["frames"] == 30 and 0 <= row["dante"]["frame by frame"]["T=1"]["mean"] <= 1
    assert row["dante"]["temporal"]["T=1"]["sd"] >= 0 and "machine" in run.stdout
    on_cluster = tmp_path / "cross-cluster.json"
    run = subprocess.run([sys.executable, str(REPO / "benchmarks" / "cross_dataset.py"), "--models",
                          f"synthetic={trained}", "--targets", "synthetic:people=5,frames=30,seed=4",
                          "--out", str(on_cluster), "--workers", "2"], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    assert json.loads(on_cluster.read_text())["rows"] == json.loads(out.read_text())["rows"]  # --workers: the same


def test_pretraining_is_a_choice_validation_makes_and_the_folds_record(tmp_path):
    """`--pretrain none,synthetic`: each fold trains its candidates from no weights and from weights
    pretrained on synthetic scenes, validation picks one, and results.json and the checkpoints say which."""
    folder = tmp_path / "pretrained"
    report = json.loads(dante("train", SCENE, "--out", str(folder), "--epochs", "3", "--patience", "2",
                              "--members", "1", "--search", "none", "--quiet", "--threads", "1", "--pretrain",
                              "none,synthetic", "--pretrain-scenes", "3", "--pretrain-scene-frames", "12",
                              "--pretrain-epochs", "2", "--json").stdout)
    folds = report["folds"]
    assert all(f["pretrain"] in ("none", "synthetic") for f in folds)
    assert all(f["choices"]["architecture"]["pretrain"] == f["pretrain"] for f in folds)
    fold = DanteModel.load(folder / "fold0.pt")
    assert [c["pretrain"] for c in fold.meta.training.extra["candidates"]] == ["none", "synthetic"]
    assert fold.meta.training.extra["cv"]["pretraining"] == {"scenes": 3, "scene_frames": 12, "other_frames": 400,
                                                              "epochs": 2, "patience": 8, "body_as_head": False}
    assert DanteModel.load(folder / "all.pt").meta.training.extra["pretrain"] in ("none", "synthetic")


def test_joint_training_is_a_start_validation_chooses_with_refits(tmp_path):
    """`--pretrain none,joint --pretrain-on OTHER --refit`: every fold trains a candidate beside the other
    data's pairs, refits the chosen one, and the checkpoints record which start won."""
    folder = tmp_path / "joint"
    report = json.loads(dante("train", SCENE, "--out", str(folder), "--epochs", "3", "--patience", "2",
                              "--members", "1", "--search", "none", "--quiet", "--threads", "1", "--refit",
                              "--pretrain", "none,joint", "--pretrain-on", "synthetic:people=8,frames=12,seed=9",
                              "--json").stdout)
    assert all(f["pretrain"] in ("none", "joint") and f["refit"] for f in report["folds"])
    fold = DanteModel.load(folder / "fold0.pt")
    assert [c["pretrain"] for c in fold.meta.training.extra["candidates"]] == ["none", "joint"]


def test_pretraining_on_the_dataset_being_trained_is_refused(tmp_path):
    """`--pretrain-on` naming the trained data itself is one line naming the option: it would see the test folds."""
    out = subprocess.run([script("dante"), "train", SCENE, "--out", str(tmp_path / "x"), "--pretrain", "other",
                          "--pretrain-on", SCENE, "--quiet"], capture_output=True, text=True, timeout=300)
    assert out.returncode != 0 and "Traceback" not in out.stderr
    assert "--pretrain-on" in out.stderr and "the dataset being trained" in out.stderr
    assert not (tmp_path / "x" / "fold0.pt").exists()


def test_a_seed_ensemble_averages_exactly_k_networks_in_every_fold(tmp_path):
    """`--seeds 2`: every fold and the all-frames model average two networks trained with two seeds, and
    the ensemble choice offers only that size."""
    folder = tmp_path / "seeds"
    report = json.loads(dante("train", SCENE, "--out", str(folder), "--epochs", "2", "--patience", "2",
                              "--seeds", "2", "--search", "none", "--quiet", "--threads", "1", "--json").stdout)
    assert all(f["members"] == 2 for f in report["folds"])
    assert all(list(f["choices"]["ensemble"]["cross_fit_f1"]) == ["2 member(s), clusterer rule 1se",
                                                                   "2 member(s), clusterer rule best"]
               for f in report["folds"])
    assert len(DanteModel.load(folder / "all.pt").members) == 2
    members = DanteModel.load(folder / "fold0.pt").members
    weights = [[p.detach().numpy() for p in m.parameters()] for m in members]
    assert not all(np.allclose(a, b) for a, b in zip(*weights))  # two seeds, two networks


def test_pretraining_from_weights_changes_what_training_starts_from():
    """A pretrained network is the starting point: fine-tuning it for one epoch ends elsewhere than
    training from fresh weights with the same seed."""
    import torch

    from dante.learn.config import SYNTHETIC, TrainConfig
    from dante.learn.model import DanteConfig
    from dante.learn.pretraining import Pretrained, synthetic_frames
    from dante.learn.training import PairSet, train_model

    config = DanteConfig()
    cfg = TrainConfig(epochs=2, patience=2, batch_size=256)
    pretrained = Pretrained({SYNTHETIC: synthetic_frames(6, sequences=3, frames=20)}, cfg, seed=0)
    init = pretrained.init(config, SYNTHETIC)
    assert pretrained.init(config, SYNTHETIC) is init and pretrained.init(config, "none") is None
    frames = load_dataset(SCENE).frames[:8]
    pairs = PairSet.build(frames, config)
    one = TrainConfig(epochs=1, patience=1, batch_size=256)
    tuned, fresh = (train_model(config, pairs, None, one, init=i).model for i in (init, None))
    first = next(iter(tuned.state_dict()))
    assert not torch.allclose(tuned.state_dict()[first], fresh.state_dict()[first])


def test_refit_folds_say_so_and_evaluate_reproduces_them(trained, tmp_path):
    """`--refit` retrains each fold on train + validation; the checkpoints say so and still score as saved."""
    folder = tmp_path / "refit"
    dante("train", SCENE, "--out", str(folder), "--epochs", "3", "--patience", "2", "--members", "1",
          "--search", "none", "--quiet", "--threads", "1", "--refit")
    fold = DanteModel.load(folder / "fold2.pt")
    assert fold.meta.refit is True and fold.meta.frames.val
    frame = load_dataset(SCENE).frames[0]
    plain = DanteModel.load(trained / "fold2.pt")  # the same settings without --refit
    assert not np.allclose(fold.affinity_matrix(frame), plain.affinity_matrix(frame))
    report = json.loads(dante("evaluate", SCENE, "--model", str(folder), "--json").stdout)
    results = json.loads((folder / "results.json").read_text())
    assert [f["T=1 f1"] for f in report["folds"]] == pytest.approx([f["T=1 f1"] for f in results["folds"]])


def test_resume_refuses_folds_trained_with_other_settings(trained):
    """A fold checkpoint trained with other epochs or another pretraining budget is not reused."""
    ds = load_dataset(SCENE)
    cv = CVConfig(members=1, search="none", train=TrainConfig(epochs=3, patience=2))
    other = CVConfig(members=1, search="none", train=TrainConfig(epochs=4, patience=2))
    budget = CVConfig(members=1, search="none", train=TrainConfig(epochs=3, patience=2),
                      pretraining=PretrainConfig(epochs=5))
    base = DanteConfig(angles=(0, 1))
    assert reusable(trained / "fold0.pt", 0, base, cv, DatasetRef.of(ds)) is not None
    assert reusable(trained / "fold0.pt", 0, base, other, DatasetRef.of(ds)) is None
    assert reusable(trained / "fold0.pt", 0, base, budget, DatasetRef.of(ds)) is None
    assert reusable(trained / "fold0.pt", 1, base, cv, DatasetRef.of(ds)) is None


def test_evaluate_json_reproduces_the_training_scores(trained):
    """`dante evaluate --json` recomputes each fold's test scores from the checkpoints."""
    report = json.loads(dante("evaluate", SCENE, "--model", str(trained), "--json").stdout)
    results = json.loads((trained / "results.json").read_text())
    assert [f["T=1 f1"] for f in report["folds"]] == pytest.approx([f["T=1 f1"] for f in results["folds"]])
    assert set(report["overall"]) >= {"T=1 f1", "T=2/3 f1", "T=1 precision", "T=1 recall", "T=1 micro_f1",
                                      "sequence T=1 f1", "causal T=1 f1"}
    for fold in report["folds"]:  # no temporal context: the causal variant is the frame-by-frame one
        if fold["temporal"] == "none":
            assert fold["causal T=1 f1"] == pytest.approx(fold["T=1 f1"])


def test_predict_held_out_writes_loadable_groups_and_affinities(trained, tmp_path):
    """Held-out predictions come in the group_names.txt layout with one line per labelled frame."""
    out, aff = tmp_path / "groups.txt", tmp_path / "aff.json"
    dante("predict", SCENE, "--model", str(trained), "--held-out", "--out", str(out), "--affinities", str(aff))
    labels = read_group_names(out)
    assert len(labels) == 60
    matrices = json.loads(aff.read_text())
    first = next(iter(matrices.values()))
    assert len(first["affinity"]) == len(first["ids"]) == 6


def test_predict_held_out_refuses_data_the_models_were_not_trained_on(trained, tmp_path):
    """Other data with the same frame keys: no fold model held these frames out, so --held-out stops."""
    out = subprocess.run([script("dante"), "predict", "synthetic:people=6,frames=60,seed=5", "--model", str(trained),
                          "--held-out", "--out", str(tmp_path / "g.txt")], capture_output=True, text=True, timeout=600)
    assert out.returncode == 2
    assert "trained on other data" in out.stderr and "Traceback" not in out.stderr
    assert not (tmp_path / "g.txt").exists()


def test_predict_without_model_uses_the_shipped_all_frames_model(tmp_path):
    """User data and no --model: the shipped all.pt predicts, not checkpoints looked for in the data folder."""
    folder = tmp_path / "mine"
    folder.mkdir()
    frame = "ID_1 0 0 0 ID_2 1 0 3.14159 ID_3 5 5 0"
    (folder / "features.txt").write_text(f"1.0 {frame}\n2.0 {frame}\n")
    out = tmp_path / "groups.txt"
    dante("predict", str(folder), "--out", str(out), "--frame-by-frame")
    labels = read_group_names(out)
    assert len(labels) == 2
    assert all(["ID_1", "ID_2"] in [sorted(g) for g in groups] for _, groups in labels.values())


@needs_data
@pytest.mark.parametrize("name", ["cocktail", "salsa"])
def test_shipped_checkpoints_reproduce_their_results(name):
    """The committed models score on their test folds what their results.json says."""
    folder = checkpoint_dir() / name
    if not (folder / "results.json").exists():
        pytest.skip(f"no shipped models for {name}")
    report = json.loads(dante("evaluate", name, "--json").stdout)
    results = json.loads((folder / "results.json").read_text())
    assert report["overall"]["T=1 f1"] == pytest.approx(results["overall"]["T=1 f1"], abs=1e-9)


def test_device_cpu_trains_the_same_weights_as_the_default(trained, tmp_path):
    """`--device cpu` (and auto on a machine without a GPU) trains bit for bit the weights of the default run."""
    import torch

    if torch.cuda.is_available():
        pytest.skip("auto picks the GPU here")
    folder = tmp_path / "cpu"
    dante("train", SCENE, "--out", str(folder), "--epochs", "3", "--patience", "2", "--members", "1",
          "--search", "none", "--quiet", "--threads", "1", "--device", "cpu")
    for name in ("fold0.pt", "all.pt"):
        ours, default = (torch.load(f / name, map_location="cpu", weights_only=True) for f in (folder, trained))
        assert all(torch.equal(ours["members"][0][k], default["members"][0][k]) for k in default["members"][0])


def test_a_local_cluster_of_two_workers_trains_the_serial_runs_weights(trained, tmp_path):
    """`--workers 2` trains each fold as a Dask task: every fold's weights, all.pt's and the scores equal the
    serial run's, and each fold's checkpoint is written."""
    import torch

    folder = tmp_path / "cluster"
    report = json.loads(dante("train", SCENE, "--out", str(folder), "--epochs", "3", "--patience", "2",
                              "--members", "1", "--search", "none", "--quiet", "--threads", "1", "--workers", "2",
                              "--json").stdout)
    serial = json.loads((trained / "results.json").read_text())
    assert [f["T=1 f1"] for f in report["folds"]] == [f["T=1 f1"] for f in serial["folds"]]
    for name in [f"fold{k}.pt" for k in range(5)] + ["all.pt"]:
        ours, theirs = (torch.load(f / name, map_location="cpu", weights_only=True) for f in (folder, trained))
        assert len(ours["members"]) == len(theirs["members"]), name
        for a, b in zip(ours["members"], theirs["members"]):
            assert all(torch.equal(a[k], b[k]) for k in b), name
        assert ours["clusterer"] == theirs["clusterer"], name


def test_a_scheduler_that_does_not_answer_is_one_line(tmp_path):
    """`--scheduler` at an address with no Dask scheduler stops with one line naming the address."""
    run = subprocess.run([script("dante"), "train", SCENE, "--out", str(tmp_path / "x"), "--epochs", "1",
                          "--quiet", "--scheduler", "tcp://127.0.0.1:9"], capture_output=True, text=True, timeout=120)
    assert run.returncode == 2 and "--scheduler tcp://127.0.0.1:9: no Dask scheduler answered" in run.stderr
    assert "Traceback" not in run.stderr and not (tmp_path / "x" / "fold0.pt").exists()


@pytest.mark.parametrize("pretrain", ["none", "synthetic"])
def test_pretrain_on_that_nothing_uses_is_refused(tmp_path, capsys, pretrain):
    """`--pretrain-on NAME` where --pretrain learns from no other dataset is one line, not silently ignored."""
    from app.cli.dante import main

    code = main(["train", SCENE, "--out", str(tmp_path / "x"), "--pretrain", pretrain, "--pretrain-on",
                 "synthetic:people=8,frames=12,seed=9", "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "--pretrain-on synthetic:people=8,frames=12,seed=9 would be ignored" in err
    assert not (tmp_path / "x").exists()
