"""Training vs held-out flow-matching loss of an insertion run's checkpoints (issue 14 diagnostic): does the
policy under- or over-fit its 200 demonstrations?

The held-out set is fresh expert demonstrations recorded with the run's settings on seeds no table uses
(default 200000..., `tcfmp-generate-insertion`'s `generate()`), so no episode of the training set is held back.
Each checkpoint's loss (`tcfmp-train`'s `heldout_flow_loss`: the training loss with the same fixed noise and
flow times for both sets) is measured on evenly spaced windows of the training demonstrations and of the
held-out ones.

    python benchmarks/insertion_heldout_loss.py \\
        --run benchmarks/results/recipe_insertion/<recipe>/insertion/low/tcfmp_p1/seed1_<stamp>.json

Writes `<out>/insertion/heldout_loss/<recipe>_seed<S>.json`; `benchmarks/report.py` renders the table.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("HF_DATASETS_OFFLINE", "1")

import lerobot_tcfmp.envs  # noqa: E402, F401  (sets MUJOCO_GL before mujoco is imported)
from lerobot_tcfmp.benchmarking.insertion import load_comparison_run  # noqa: E402
from lerobot_tcfmp.benchmarking.provenance import REPO_ROOT, git_info, machine_info  # noqa: E402
from lerobot_tcfmp.data.atomic import write_json_atomic  # noqa: E402

logger = logging.getLogger("insertion_heldout_loss")

HELDOUT_START_SEED = 200_000  # disjoint from the demonstrations (0...), evaluation (100000...), DAgger (300000...)


def load_windows(root: Path, policy_cfg, seed: int = 0):
    """`InMemoryWindows` of the LeRobotDataset at `root` with the policy's delta timestamps."""
    from lerobot.datasets.factory import resolve_delta_timestamps
    from lerobot.datasets.lerobot_dataset import LeRobotDataset, LeRobotDatasetMetadata

    from lerobot_tcfmp.data.in_memory_windows import InMemoryWindows

    meta = LeRobotDatasetMetadata(f"local/{root.name}", root=root)
    dataset = LeRobotDataset(
        f"local/{root.name}", root=root, delta_timestamps=resolve_delta_timestamps(policy_cfg, meta)
    )
    return InMemoryWindows(dataset, drop_n_last_frames=getattr(policy_cfg, "drop_n_last_frames", 0), seed=seed)


def checkpoint_losses(pretrained_dir: Path, train_root: Path, heldout_root: Path, windows: int, batch_size: int):
    """(train loss, held-out loss, windows each) of the checkpoint in `pretrained_dir`."""
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata
    from lerobot.policies import make_policy, make_pre_post_processors
    from lerobot.utils.import_utils import register_third_party_plugins

    from lerobot_tcfmp.scripts.train import heldout_flow_loss

    register_third_party_plugins()
    cfg = PreTrainedConfig.from_pretrained(pretrained_dir)
    cfg.pretrained_path, cfg.device = pretrained_dir, "cpu"
    policy = make_policy(cfg=cfg, ds_meta=LeRobotDatasetMetadata(f"local/{train_root.name}", root=train_root))
    preprocessor, _ = make_pre_post_processors(policy_cfg=cfg, pretrained_path=pretrained_dir)
    train_w, heldout_w = load_windows(train_root, cfg), load_windows(heldout_root, cfg)
    heldout_starts = heldout_w.evenly_spaced_starts(windows)
    train_starts = train_w.evenly_spaced_starts(len(heldout_starts))
    return (
        heldout_flow_loss(policy, preprocessor, train_w, train_starts, batch_size),
        heldout_flow_loss(policy, preprocessor, heldout_w, heldout_starts, batch_size),
        len(heldout_starts),
    )


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        description=__doc__.split("\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--run", type=Path, required=True, help="an insertion_comparison.py result file")
    p.add_argument("--heldout-episodes", type=int, default=50)
    p.add_argument("--heldout-start-seed", type=int, default=HELDOUT_START_SEED)
    p.add_argument("--windows", type=int, default=2000, help="windows per set (evenly spaced)")
    p.add_argument("--batch-size", type=int, default=256)
    p.add_argument("--data-root", type=Path, default=REPO_ROOT / "outputs/bench_data")
    p.add_argument("--out", type=Path, default=REPO_ROOT / "benchmarks/results")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    run, train_root = load_comparison_run(args.run)
    gen = run["data"]["generation"]
    if args.heldout_start_seed <= gen["seeds"][1]:
        raise SystemExit(f"--heldout-start-seed {args.heldout_start_seed} overlaps the demonstrations' seeds")
    heldout_root = args.data_root / f"insertion_{run['noise']}" / f"heldout_{args.heldout_start_seed}"
    if not (heldout_root / "meta/info.json").is_file():
        from lerobot_tcfmp.data.insertion_demos import generate

        logger.info("Recording %d held-out demonstrations -> %s", args.heldout_episodes, heldout_root)
        generate(root=heldout_root, repo_id=f"local/{heldout_root.name}", episodes=args.heldout_episodes,
                 noise=run["noise"], instruction=run["instruction"], seed=args.heldout_start_seed,
                 progress=False)  # fmt: skip
    points = []
    for c in run["checkpoints"]:
        path = Path(c["path"])
        if not (path / "config.json").is_file():
            raise SystemExit(f"checkpoint {path} of {args.run} is gone")
        train_loss, heldout_loss, n = checkpoint_losses(path, train_root, heldout_root, args.windows, args.batch_size)
        points.append({"step": c["step"], "train_loss": train_loss, "heldout_loss": heldout_loss,
                       "windows_each": n, "pc_success": c["pc_success"]})  # fmt: skip
        logger.info("step %d: train %.4f, held-out %.4f", c["step"], train_loss, heldout_loss)
    # <out>/recipe_insertion/<recipe>/insertion/<noise>/<method>/seed*.json names its recipe; a Table II run its method
    folder = args.run.resolve().parents[3]
    recipe = folder.name if folder.parent.name == "recipe_insertion" else run["method"]
    result = {
        "benchmark": "insertion_heldout_loss",
        "command": ["python", "benchmarks/insertion_heldout_loss.py", *(argv if argv is not None else sys.argv[1:])],
        "run": str(args.run),
        "recipe": recipe,
        "seed": run["seed"],
        "noise": run["noise"],
        "train_episodes": run["data"]["episodes"],
        "heldout_episodes": args.heldout_episodes,
        "heldout_start_seed": args.heldout_start_seed,
        "points": points,
        "machine": machine_info("cpu"),
        "git": git_info(),
    }
    write_json_atomic(args.out / "insertion" / "heldout_loss" / f"{recipe}_seed{run['seed']}.json", result)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
