"""Shared fixtures: the offline PushT data, tiny TC-FMP configs, offline HF settings."""

import os
import sys
from pathlib import Path

import pytest
from benchmark_helpers import BENCH, run_checked

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("HF_DATASETS_OFFLINE", "1")
os.environ.setdefault("WANDB_MODE", "disabled")

REPO_ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO_ROOT


# The insertion comparison's quick runs (`--quick`), shared by tests/benchmarks/ and tests/experiments/.
INSERTION_P2 = "Insert the white dynamic adapter into the black stationary adapter."
INSERTION_P2_FLAGS = ["--horizons", "2", "8", "4", "--noise-temperature", "0.5", "--lr", "0.002",
                      "--guidance-scale", "1.5", "--episode-clock"]  # fmt: skip


@pytest.fixture(scope="session")
def insertion_bench(tmp_path_factory) -> dict:
    """Two quick runs (tcfmp_p2 with its horizons, noise temperature, lr, w and the episode clock given, diffusion
    with the config's) and a quick reference; paths of their files."""
    root = tmp_path_factory.mktemp("insertion_bench")
    out = root / "results"
    files = {}
    runner = [sys.executable, str(BENCH / "insertion_comparison.py"), "--task", "insertion", "--noise", "low"]
    common = ["--seed", "0", "--quick", "--out", str(out), "--data-root", str(root / "data")]
    for method, extra in (("tcfmp_p2", INSERTION_P2_FLAGS), ("diffusion", [])):
        run_checked([*runner, "--method", method, *common, "--work-dir", str(root / "work"), *extra])
        found = sorted((out / "insertion" / "low" / method).glob("*.json"))
        assert len(found) == 1 and not found[0].name.endswith(".partial.json"), found
        files[method] = found[0]
    run_checked([sys.executable, str(BENCH / "insertion_reference.py"), "--noise", "low", "--quick", "--out", str(out)])
    files["reference"] = out / "insertion" / "reference_low.json"
    files["out"], files["data"] = out, root / "data"
    return files
