"""Training-step time of the state-based PushT TC-FMP (the main job's network) per optimiser implementation.

One step = flow-matching loss, backward, gradient clipping, optimiser step, on a synthetic batch with
the main job's shapes (agent position 2-D + 16-D keypoints, H_o = 2, H_p = 16, 2-D actions, 384-D text).
Variants: torch's default AdamW (a Python loop over the parameter tensors on the CPU) vs the fused
kernel (`lerobot_tcfmp.optim.FusedAdamWConfig`), and gradient clipping with and without `foreach`.
Median over `--repeats` blocks of `--steps` steps after a warm-up, the variants taking turns.

    python experiments/train_step_speed.py              # -> benchmarks/results/train_step_speed.json
    python experiments/train_step_speed.py --quick --out /tmp/speed.json
"""

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import torch

from lerobot.configs.types import FeatureType, PolicyFeature

from lerobot_tcfmp.benchmarking.provenance import git_info, machine_info
from lerobot_tcfmp.benchmarking.pusht import MODE_CONFIGS
from lerobot_tcfmp.files import write_json_atomic
from lerobot_tcfmp.tcfmp.configuration_tcfmp import TCFMPConfig
from lerobot_tcfmp.tcfmp.modeling_tcfmp import TCFMPModel

MAIN_JOB_CONFIG = MODE_CONFIGS["state"]

VARIANTS = {  # name: (fused AdamW, foreach gradient clipping)
    "adamw_default+clip_default": (False, None),
    "adamw_default+clip_foreach": (False, True),
    "adamw_fused+clip_foreach": (True, True),
}


def main_job_model() -> TCFMPModel:
    """The main job's network: the U-Net sizes of configs/pusht_state_cpu.json, PushT's state shapes."""
    saved = json.loads(MAIN_JOB_CONFIG.read_text())["policy"]
    cfg = TCFMPConfig(
        input_features={
            "observation.state": PolicyFeature(FeatureType.STATE, (2,)),
            "observation.environment_state": PolicyFeature(FeatureType.ENV, (16,)),
        },
        output_features={"action": PolicyFeature(FeatureType.ACTION, (2,))},
        device="cpu",
        push_to_hub=False,
        **{k: saved[k] for k in ("down_dims", "kernel_size", "n_groups", "time_embed_dim", "horizon", "n_obs_steps")},
    )
    torch.manual_seed(0)
    return TCFMPModel(cfg)


def make_step(fused: bool, foreach, batch_size: int):
    """One training step of a fresh main-job model with the given optimiser and clipping variant."""
    model = main_job_model()
    opt = torch.optim.AdamW(
        model.parameters(), lr=1e-3, betas=(0.95, 0.999), weight_decay=1e-6, **({"fused": True} if fused else {})
    )
    b = batch_size
    batch = {
        "observation.state": torch.randn(b, 2, 2),
        "observation.environment_state": torch.randn(b, 2, 16),
        "action": torch.randn(b, 16, 2),
        "action_is_pad": torch.zeros(b, 16, dtype=torch.bool),
    }
    text = torch.randn(b, 384)

    def step():
        model.compute_loss(batch, text).mean().backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 10.0, foreach=foreach)
        opt.step()
        opt.zero_grad()

    return step


def time_variants(batch_size: int, steps: int, repeats: int, warmup: int) -> dict[str, list[float]]:
    """ms per step of each variant; the variants take turns block by block, so drifts of the machine's
    speed hit all of them alike."""
    step_fns = {name: make_step(fused, foreach, batch_size) for name, (fused, foreach) in VARIANTS.items()}
    for fn in step_fns.values():
        for _ in range(warmup):
            fn()
    blocks = {name: [] for name in step_fns}
    for _ in range(repeats):
        for name, fn in step_fns.items():
            t0 = time.perf_counter()
            for _ in range(steps):
                fn()
            blocks[name].append((time.perf_counter() - t0) / steps * 1000)
    return blocks


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--batch-size", type=int, default=64)
    p.add_argument("--steps", type=int, default=100)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--warmup", type=int, default=30)
    p.add_argument("--quick", action="store_true", help="3 steps x 1 block, for the tests")
    p.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "results" / "train_step_speed.json")
    args = p.parse_args(argv)
    if args.quick:
        args.steps, args.repeats, args.warmup = 3, 1, 1
    rows = {}
    for name, blocks in time_variants(args.batch_size, args.steps, args.repeats, args.warmup).items():
        fused, foreach = VARIANTS[name]
        rows[name] = {
            "fused_adamw": fused,
            "clip_foreach": bool(foreach),
            "ms_per_step_median": statistics.median(blocks),
            "ms_per_step_blocks": blocks,
            "samples_per_s": args.batch_size * 1000 / statistics.median(blocks),
        }
        print(f"{name}: {rows[name]['ms_per_step_median']:.1f} ms/step", flush=True)
    write_json_atomic(
        args.out,
        {
            "benchmark": "train_step_speed",
            "batch_size": args.batch_size,
            "steps": args.steps,
            "repeats": args.repeats,
            "torch_threads": torch.get_num_threads(),
            "machine": machine_info("cpu"),
            "git": git_info(),
            "variants": rows,
            "command": ["python", "experiments/train_step_speed.py", *(argv or sys.argv[1:])],
        },
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
