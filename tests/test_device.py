"""`--device`: what each name stands for here, and a GPU torch cannot see refused in one line."""

import subprocess

import pytest
import torch

from dante.errors import InputError
from dante.learn.checkpoint import DanteModel
from dante.learn.device import current, resolve, use_device
from dante.resources import checkpoint_dir

from conftest import script

no_gpu = pytest.mark.skipif(torch.cuda.is_available(), reason="a CUDA GPU is here")


@no_gpu
def test_auto_is_the_cpu_without_a_gpu():
    """auto picks the CPU where torch sees no GPU (this CPU build of torch)."""
    assert resolve("auto").type in ("cpu", "mps")


@no_gpu
@pytest.mark.slow  # a subprocess that starts torch
def test_cuda_without_a_gpu_is_one_line_naming_the_way_out():
    """`dante predict --device cuda` on a CPU build stops before any work with the option and what to use."""
    run = subprocess.run([script("dante"), "predict", "synthetic:people=4,frames=3", "--out", "/dev/null",
                          "--device", "cuda"], capture_output=True, text=True, timeout=120)
    assert run.returncode == 2 and "--device cuda" in run.stderr and "--device cpu" in run.stderr, run.stderr
    assert "Traceback" not in run.stderr


def test_an_unknown_device_is_refused():
    """A name that is not auto, cpu, cuda or mps is an input error naming the choices."""
    with pytest.raises(InputError, match="auto, cpu, cuda, mps"):
        resolve("tpu")


def test_checkpoints_load_onto_the_device_in_use_and_save_from_cpu_copies():
    """A shipped checkpoint loads onto the device set (the CPU here), and what it saves is CPU tensors."""
    use_device("cpu")
    model = DanteModel.load(checkpoint_dir() / "cocktail" / "all.pt")
    assert current().type == "cpu" and all(p.device.type == "cpu" for p in model.members[0].parameters())
    state = model.to_state()
    assert all(v.device.type == "cpu" for sd in state["members"] for v in sd.values())
