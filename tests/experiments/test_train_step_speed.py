"""experiments/train_step_speed.py at its `--quick` budget."""

import json
import sys

from benchmark_helpers import REPO_ROOT, run_script


def test_train_step_speed_quick(tmp_path):
    """The training-step benchmark times every optimiser variant on the main job's network."""
    out = tmp_path / "speed.json"
    proc = run_script(
        [sys.executable, REPO_ROOT / "experiments" / "train_step_speed.py", "--quick", "--out", out], timeout=300
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    result = json.loads(out.read_text())
    assert set(result["variants"]) == {
        "adamw_default+clip_default",
        "adamw_default+clip_foreach",
        "adamw_fused+clip_foreach",
    }
    assert all(v["ms_per_step_median"] > 0 and len(v["ms_per_step_blocks"]) == 1 for v in result["variants"].values())
