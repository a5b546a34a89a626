"""Offline action-chunk error of an insertion run's checkpoints (Table II diagnostic): does the policy's sampler
reproduce the demonstrated actions on its own training windows, before any rollout?

For each checkpoint: the first H_a actions the policy samples (its own `predict_action_chunk`, its own sampler)
against the demonstrated ones, on evenly spaced windows of its training demonstrations, as the mean squared
error in normalised action units (MIN_MAX: [-1, 1] per dimension), beside the error of always predicting 0 (the
middle of each dimension's range) and of always predicting the dataset's mean action (the best constant).
A policy at or above the second has learned nothing usable about its actions, whatever its training loss. SFP
streams each chunk on from where the previous one ended; here it starts on the demonstrated current action (as
if its previous chunk had ended on the demonstration), and only the actions it predicts, 2..H_a, are scored.

    python benchmarks/insertion_chunk_error.py \\
        --run benchmarks/results/insertion/low/diffusion/seed0_<stamp>.json

Writes `<out>/insertion/chunk_error/<noise>_<method>_seed<S>_<run stamp>.json`; `benchmarks/report.py` renders
the table.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("HF_DATASETS_OFFLINE", "1")

from insertion_heldout_loss import load_windows  # noqa: E402
from insertion_noise_split import parse_override  # noqa: E402

import lerobot_tcfmp.envs  # noqa: E402, F401  (sets MUJOCO_GL before mujoco is imported)
from lerobot_tcfmp.benchmarking.checkpoint_eval import apply_policy_overrides  # noqa: E402
from lerobot_tcfmp.benchmarking.insertion import load_comparison_run  # noqa: E402
from lerobot_tcfmp.benchmarking.provenance import REPO_ROOT, git_info, machine_info  # noqa: E402
from lerobot_tcfmp.data.atomic import write_json_atomic  # noqa: E402
from lerobot_tcfmp.sfp.modeling_sfp import mean_action  # noqa: E402

logger = logging.getLogger("insertion_chunk_error")


def chunk_errors(
    pretrained_dir: Path, train_root: Path, windows: int, batch_size: int, overrides: dict | None = None, seed: int = 0
) -> dict:
    """{"mse", "mse_predict_zero", "mse_per_dim", "mse_zero_per_dim", "windows"} of one checkpoint; `overrides`
    replaces saved config fields (e.g. another sampler), as the rollout diagnostics' `--override` does."""
    import torch

    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata
    from lerobot.policies import make_policy, make_pre_post_processors
    from lerobot.utils.import_utils import register_third_party_plugins

    register_third_party_plugins()
    cfg = PreTrainedConfig.from_pretrained(pretrained_dir)
    cfg.pretrained_path, cfg.device = pretrained_dir, "cpu"
    apply_policy_overrides(cfg, overrides)
    meta = LeRobotDatasetMetadata(f"local/{train_root.name}", root=train_root)
    policy = make_policy(cfg=cfg, ds_meta=meta)
    policy.eval()
    mean = torch.tensor(mean_action(meta.stats, cfg.normalization_mapping.get("ACTION")))
    preprocessor, _ = make_pre_post_processors(policy_cfg=cfg, pretrained_path=pretrained_dir)
    w = load_windows(train_root, cfg)
    starts = w.evenly_spaced_starts(windows)
    current = cfg.n_obs_steps - 1
    # SFP's first action is its start, the demonstrated one here: score the actions it predicts
    first = 1 if cfg.type == "sfp" else 0
    squared, zero, at_mean = [], [], []
    with torch.no_grad(), torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        for i in range(0, len(starts), batch_size):
            batch = preprocessor(w.batch(starts[i : i + batch_size]))
            if hasattr(policy, "reset"):
                policy.reset()  # offline: no queued observations or previous chunk
            truth = batch["action"][:, current : current + cfg.n_action_steps]
            # SFP streams on from where its previous chunk ended: start it on the demonstrated current action
            start = {"start": truth[:, 0]} if cfg.type == "sfp" else {}
            predicted = policy.predict_action_chunk(batch, **start)  # (B, H_a, A), normalised
            truth, predicted = truth[:, first:], predicted[:, first:]
            squared.append(((predicted - truth) ** 2).mean(dim=1))
            zero.append((truth**2).mean(dim=1))
            at_mean.append(((truth - mean) ** 2).mean(dim=1))
    squared, zero = torch.cat(squared), torch.cat(zero)
    return {
        "windows": len(starts),
        "scored_actions": f"{first + 1}..{cfg.n_action_steps} of the chunk's first {cfg.n_action_steps}",
        "mse": squared.mean().item(),
        "mse_predict_zero": zero.mean().item(),
        "mse_predict_mean": torch.cat(at_mean).mean().item(),
        "mse_per_dim": [round(v, 5) for v in squared.mean(0).tolist()],
        "mse_zero_per_dim": [round(v, 5) for v in zero.mean(0).tolist()],
    }


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        description=__doc__.split("\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--run", type=Path, required=True, help="an insertion_comparison.py result file")
    p.add_argument("--last-only", action="store_true", help="only the run's last checkpoint")
    p.add_argument("--windows", type=int, default=256, help="training windows (evenly spaced)")
    p.add_argument("--batch-size", type=int, default=64)
    p.add_argument(
        "--override", type=parse_override, action="append", default=[], help="policy config field=value (repeat)"
    )
    p.add_argument("--tag", default="", help="suffix of the result file's name (e.g. for an --override)")
    p.add_argument("--out", type=Path, default=REPO_ROOT / "benchmarks/results")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    run, train_root = load_comparison_run(args.run)
    checkpoints = run["checkpoints"][-1:] if args.last_only else run["checkpoints"]
    points = []
    for c in checkpoints:
        path = Path(c["path"])
        if not (path / "config.json").is_file():
            raise SystemExit(f"checkpoint {path} of {args.run} is gone")
        errors = chunk_errors(path, train_root, args.windows, args.batch_size, dict(args.override))
        points.append({"step": c["step"], "pc_success": c["pc_success"], **errors})
        logger.info("step %d: chunk MSE %.4f (0: %.4f)", c["step"], errors["mse"], errors["mse_predict_zero"])
    result = {
        "benchmark": "insertion_chunk_error",
        "command": ["python", "benchmarks/insertion_chunk_error.py", *(argv if argv is not None else sys.argv[1:])],
        "run": str(args.run),
        "method": run["method"],
        "seed": run["seed"],
        "noise": run["noise"],
        "lr": (run.get("optimizer") or {}).get("lr"),
        "environment_state": ((run.get("policy_config") or {}).get("normalization_mapping") or {}).get("ENV"),
        "policy_overrides": dict(args.override),
        "points": points,
        "machine": machine_info("cpu"),
        "git": git_info(),
    }
    stamp = args.run.stem.rsplit("_", 1)[-1]
    name = f"{run['noise']}_{run['method']}_seed{run['seed']}_{stamp}{'_' + args.tag if args.tag else ''}.json"
    write_json_atomic(args.out / "insertion" / "chunk_error" / name, result)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
