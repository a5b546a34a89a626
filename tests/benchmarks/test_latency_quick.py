"""The latency benchmark's quick mode runs and writes a well-formed table (no timing is asserted)."""

import importlib.util
import json
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, REPO / "benchmarks" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_latency_quick(tmp_path):
    result = _load("latency").main(["--quick", "--out", str(tmp_path)])
    saved = json.loads((tmp_path / "latency.json").read_text())
    assert saved["quick"] is True and saved["rows"] == json.loads(json.dumps(result["rows"]))
    by_name = {r["name"]: r for r in saved["rows"]}
    # network passes per chunk are exact counts: DDPM 100, DDIM 10, Euler S, Heun 2S; CFG batched = batch 2
    assert by_name["Diffusion Policy DDPM-100"]["passes_per_chunk"] == 100
    assert by_name["Diffusion Policy DDIM-10"]["passes_per_chunk"] == 10
    assert by_name["FMP Euler-2"]["passes_per_chunk"] == 2 and by_name["FMP Euler-2"]["batch_per_pass"] == 1
    batched, two_pass = by_name["TC-FMP Heun-2 CFG batched"], by_name["TC-FMP Heun-2 CFG two-pass"]
    assert (batched["passes_per_chunk"], batched["batch_per_pass"]) == (4, 2)
    assert (two_pass["passes_per_chunk"], two_pass["batch_per_pass"]) == (8, 1)
    sfp = by_name["SFP Euler-8 (1 pass per streamed action)"]
    assert (sfp["passes_per_chunk"], sfp["batch_per_pass"]) == (8, 1)  # one MLP pass per action
    assert by_name["Diffusion Policy DDPM-100"]["ratio_to_ddpm100"] == 1.0
    assert all(r["median_ms"] > 0 and r["p90_ms"] >= r["median_ms"] for r in saved["rows"])
    assert {t["method"] for t in saved["training"]} == {"tcfmp", "diffusion"}
    table = (tmp_path / "latency.md").read_text()
    assert "TC-FMP Heun-2 CFG batched" in table and "samples/s" in table


def test_latency_of_trained_checkpoints(tmp_path):
    """`--checkpoints`: a saved checkpoint timed as saved and with a 1-step unguided sampler; passes counted."""
    from policy_helpers import tiny_image_checkpoint

    ckpt = tiny_image_checkpoint(tmp_path / "ckpt", n_obs_steps=2)
    latency = _load("latency")
    result = latency.main(
        [
            "--out",
            str(tmp_path),
            "--name",
            "pair",
            "--chunks",
            "2",
            "--warmup",
            "1",
            "--checkpoints",
            f"teacher={ckpt}",
            f"student={ckpt}@num_inference_steps=1,guidance_scale=1,time_grid=jump,time_grid_jump=0.9",
        ]
    )
    saved = json.loads((tmp_path / "pair.json").read_text())
    assert [r["name"] for r in saved["rows"]] == ["teacher", "student"] == [r["name"] for r in result["rows"]]
    teacher, student = saved["rows"]
    assert (teacher["passes_per_chunk"], teacher["batch_per_pass"]) == (2, 2)  # Euler-2, batched CFG (w = 3)
    assert (student["passes_per_chunk"], student["batch_per_pass"]) == (1, 1)
    assert student["overrides"] == {
        "num_inference_steps": 1,
        "guidance_scale": 1,
        "time_grid": "jump",
        "time_grid_jump": 0.9,
    }
    assert (
        teacher["ratio_to_first"] == 1.0
        and "| student | euler-1, w=1, grid jump |" in (tmp_path / "pair.md").read_text()
    )
    with pytest.raises(SystemExit):
        latency.main(["--out", str(tmp_path), "--checkpoints", "no-label-here"])
    with pytest.raises(SystemExit, match="no TCFMPConfig fields"):
        latency.main(["--out", str(tmp_path), "--checkpoints", f"x={ckpt}@num_inference_stepz=1"])
    assert latency.parse_checkpoint_spec("a=p@batched_cfg=false,optimizer_lr=1e-4,time_grid=jump")[2] == {
        "batched_cfg": False,
        "optimizer_lr": 1e-4,
        "time_grid": "jump",
    }
