"""Sampler sweep: one TC-FMP checkpoint rolled out in PushT (`--mode` state or image) with each solver at each cost.

Evaluation only: the same weights, the saved config with `solver`, `num_inference_steps` and
`guidance_scale` replaced (with `--noise-temperatures`, also the standard deviation of the initial
noise; with `--time-grids`, where the steps fall: "uniform", "front_loaded:<power>", "jump:<t>",
`lerobot_tcfmp.flow.time_grids`). The cost axis is velocity evaluations per chunk (network passes
without CFG; with batched CFG each evaluation is one pass of batch 2B, with two-pass CFG two passes).
Step counts per solver: `DEFAULT_STEPS` (costs 1 to 40), or `--steps` for every solver.

One result file per checkpoint, rewritten atomically after every sampler, and resumable: an entry
already in the file is skipped.

    python experiments/sampler_sweep.py \
        --checkpoint outputs/pusht_main_state_seed0/train/checkpoints/last/pretrained_model \
        --train-seed 0 --out benchmarks/results/recipe/sampler/seed0.json
"""

from __future__ import annotations

import offline_env  # noqa: F401  (first: offline, no wandb, quiet tqdm)

import argparse
import json
import logging
import sys
import time
from pathlib import Path

from lerobot_tcfmp.benchmarking.provenance import git_info, machine_info
from lerobot_tcfmp.benchmarking.pusht import evaluate_checkpoint
from lerobot_tcfmp.files import write_json_atomic
from lerobot_tcfmp.flow.solvers import SOLVERS, num_evaluations
from lerobot_tcfmp.flow.time_grids import time_grid_fields
from lerobot_tcfmp.rollout.evaluate import EVAL_START_SEED

logger = logging.getLogger("sampler_sweep")

# heun_final_euler with 1 step is Euler-1, so it starts at 2 steps.
DEFAULT_STEPS = {
    "euler": (1, 2, 3, 5, 10, 20, 40),
    "heun": (1, 2, 3, 5, 10, 20),
    "heun_final_euler": (2, 3, 5, 10, 20),
    "midpoint": (1, 2, 3, 5, 10, 20),
}
SCHEMA_VERSION = 1


def entry_key(
    solver: str,
    steps: int,
    guidance_scale: float,
    n_action_steps: int | None = None,
    noise_temperature: float | None = None,
    time_grid: str | None = None,
) -> str:
    """The result file's key of one sampler; the suffixes only for settings given (older keys unchanged)."""
    return (
        f"{solver}-{steps}-w{guidance_scale:g}"
        + (f"-ha{n_action_steps}" if n_action_steps else "")
        + (f"-t{noise_temperature:g}" if noise_temperature is not None else "")
        + (f"-grid_{time_grid}" if time_grid is not None else "")
    )


def plan(
    solvers: list[str],
    steps: list[int] | None,
    guidance_scales: list[float],
    temperatures: list[float | None] = (None,),
    grids: list[str | None] = (None,),
) -> list[tuple[str, int, float, float | None, str | None]]:
    """(solver, steps, w, initial-noise temperature, time grid; None = the saved one) to evaluate: `steps`
    for every solver, or each solver's DEFAULT_STEPS."""
    return [
        (solver, n, w, t, g)
        for g in grids
        for t in temperatures
        for w in guidance_scales
        for solver in solvers
        for n in (steps or DEFAULT_STEPS[solver])
    ]


def run(args: argparse.Namespace) -> dict:
    checkpoint = args.checkpoint.resolve()
    saved = json.loads((checkpoint / "config.json").read_text())
    if args.out.is_file():
        result = json.loads(args.out.read_text())
        if result.get("checkpoint") != str(checkpoint) or result.get("start_seed") != args.start_seed:
            raise SystemExit(
                f"{args.out} holds a sweep of {result.get('checkpoint')} from seed "
                f"{result.get('start_seed')}, not {checkpoint} from seed {args.start_seed}: "
                "pass another --out."
            )
    else:
        result = {
            "schema_version": SCHEMA_VERSION,
            "benchmark": "sampler_sweep",
            "checkpoint": str(checkpoint),
            "train_seed": args.train_seed,
            "label": args.label,
            "mode": args.mode,
            "policy_config": saved,
            "episodes": args.episodes,
            "start_seed": args.start_seed,
            "eval_batch_size": args.eval_batch_size,
            "machine": machine_info("cpu"),
            "git": git_info(),
            "command": ["python", "experiments/sampler_sweep.py", *args.argv],
            "entries": {},
        }
    todo = plan(args.solvers, args.steps, args.guidance, args.noise_temperatures or [None], args.time_grids or [None])
    for i, (solver, steps, w, temperature, grid) in enumerate(todo):
        key = entry_key(solver, steps, w, args.n_action_steps, temperature, grid)
        if key in result["entries"]:
            logger.info("[%d/%d] %s: done already", i + 1, len(todo), key)
            continue
        t0 = time.perf_counter()
        numbers = evaluate_checkpoint(
            checkpoint,
            args.mode,
            n_episodes=args.episodes,
            batch_size=args.eval_batch_size,
            start_seed=args.start_seed,
            policy_overrides={
                "solver": solver,
                "num_inference_steps": steps,
                "guidance_scale": w,
                **({"n_action_steps": args.n_action_steps} if args.n_action_steps else {}),
                **({"noise_temperature": temperature} if temperature is not None else {}),
                **(time_grid_fields(grid) if grid is not None else {}),
            },
        )
        evaluations = num_evaluations(solver, steps)
        guided = saved.get("use_text", False) and w != 1.0
        numbers.update(
            solver=solver,
            steps=steps,
            guidance_scale=w,
            velocity_evaluations=evaluations,
            network_calls=evaluations * (2 if guided and not saved.get("batched_cfg", True) else 1),
            cfg_batch_factor=2 if guided else 1,
            n_action_steps=args.n_action_steps or saved["n_action_steps"],
            noise_temperature=temperature if temperature is not None else saved.get("noise_temperature", 1.0),
            time_grid=grid or saved.get("time_grid", "uniform"),
        )
        result["entries"][key] = numbers
        write_json_atomic(args.out, result)
        logger.info(
            "[%d/%d] %s: success %.0f%%, avg max reward %.3f (%.0f s)",
            i + 1,
            len(todo),
            key,
            numbers["pc_success"],
            numbers["avg_max_reward"],
            time.perf_counter() - t0,
        )
    return result


def main(argv: list[str] | None = None) -> int:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s", force=True)
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--checkpoint", type=Path, required=True, help="a pretrained_model folder")
    p.add_argument("--train-seed", type=int, required=True, help="recorded with the result")
    p.add_argument("--label", default="", help="free text recorded with the result (the recipe)")
    p.add_argument("--mode", choices=("state", "image"), default="state", help="the checkpoint's PushT observations")
    p.add_argument("--solvers", nargs="+", default=list(SOLVERS), choices=SOLVERS)
    p.add_argument(
        "--steps",
        nargs="+",
        type=int,
        default=None,
        help="step counts for every solver (default: DEFAULT_STEPS per solver)",
    )
    p.add_argument("--guidance", nargs="+", type=float, default=[1.0], help="guidance scales w")
    p.add_argument(
        "--n-action-steps",
        type=int,
        default=None,
        help="H_a executed per chunk (default: the saved config's); an evaluation-only change",
    )
    p.add_argument(
        "--noise-temperatures",
        nargs="+",
        type=float,
        default=None,
        help="standard deviations of the initial noise (default: the saved config's; 0 = integrate from the "
        "origin, a deterministic policy); an evaluation-only change",
    )
    p.add_argument(
        "--time-grids",
        nargs="+",
        default=None,
        help="inference time grids: uniform, front_loaded:<power>, jump:<t> (default: the saved config's); "
        "an evaluation-only change",
    )
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--eval-batch-size", type=int, default=50)
    p.add_argument(
        "--start-seed",
        type=int,
        default=EVAL_START_SEED,
        help="first evaluation seed; choose settings on another range (e.g. 200000) than the one "
        "the results are reported on (100000), so the choice is not fitted to the report's seeds",
    )
    p.add_argument("--out", type=Path, required=True)
    argv = sys.argv[1:] if argv is None else list(argv)
    args = p.parse_args(argv)
    for spec in args.time_grids or []:
        try:
            time_grid_fields(spec)
        except ValueError as e:
            p.error(str(e))
    args.argv = argv
    run(args)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
