"""Bimanual insertion comparison runner (TC-FMP paper, Table II): train one method, evaluate all its checkpoints.

One call = one (method, noise, seed) run, state-based (the 36-D `agent_pos`):
1. record the demonstrations once per noise level (`tcfmp-generate-insertion`'s `generate()`: 200
   successful expert episodes, seeds 0, 1, ... (one per attempt), task P1) into
   `<data-root>/insertion_<noise>/base`, and derive from it, frames untouched
   (`lerobot_tcfmp.data.dataset_variants`): `p2`..`p4` (the task string replaced by P2..P4) and `dp`
   (the state also stored as `observation.environment_state`, which LeRobot's diffusion policy needs);
2. train with `tcfmp-train` (K evenly spaced checkpoints, `--save_freq=steps/K`);
3. evaluate EVERY checkpoint through LeRobot's eval code with `--env.type=bimanual_insertion
   --env.noise=<noise> --env.obs_type=state` (DP: `environment_state_agent_pos`, the same numbers twice),
   the env's instruction = the run's prompt, on seeds 100000, 100001, ... (the generator's seeds are
   checked to be disjoint from them);
4. write `<out>/insertion/<noise>/<method>/seed<S>_<host>_<UTC timestamp>.json`
   (`lerobot_tcfmp.benchmarking.runs`).

Per checkpoint: success rate, mean return in the env's [31] form (`avg_sum_reward`), per-episode returns
and successes, rollout time per episode. The normalised return (docs/bimanual_insertion.md) is computed
by the report against `benchmarks/insertion_reference.py`'s do-nothing and expert returns on the same seeds.

Methods (same data, steps, batch size, horizons, seed and eval seeds for all): tcfmp_p1..tcfmp_p4
(TC-FMP, `configs/insertion_state_cpu.json`, the dataset's task string P1..P4), fmp (no text), sfp
(FiLM-MLP velocity, `start_from_state=false`: the actions are deltas), diffusion (LeRobot's, the same
U-Net widths and horizons).

    python benchmarks/insertion_comparison.py --method tcfmp_p1 --noise low --seed 0
    python benchmarks/insertion_comparison.py --method diffusion --noise high --seed 0   # DDIM-10, Table II's
    python benchmarks/insertion_comparison.py --method fmp --noise low --seed 0 --quick --out /tmp/res
"""

from __future__ import annotations

import offline_env  # noqa: F401  (first: offline, no wandb, quiet tqdm)

import argparse
import json
import logging
import shutil
from pathlib import Path

from comparison_protocol import TABLE_DIFFUSION_STEPS, load_config, table_lr

import lerobot_tcfmp.envs  # noqa: F401  (sets MUJOCO_GL before mujoco is imported)
from lerobot_tcfmp.benchmarking.insertion import NOISES
from lerobot_tcfmp.benchmarking.provenance import REPO_ROOT
from lerobot_tcfmp.benchmarking.runs import (
    QUICK_COMMON,
    add_resume_flag,
    budget_flags,
    horizon_flags,
    policy_flags,
    result_header,
    run_budget,
    run_name,
    runner_main,
    tcfmp_train_command,
    train_and_evaluate,
)
from lerobot_tcfmp.envs.bimanual_insertion.constants import EPISODE_LENGTH, FPS  # 6 s at 50 Hz
from lerobot_tcfmp.envs.bimanual_insertion.prompts import PROMPTS as PROMPT_TEXTS
from lerobot_tcfmp.files import write_json_atomic
from lerobot_tcfmp.rollout.evaluate import (
    EVAL_BATCH_SIZE,
    EVAL_START_SEED,
    evaluate_in_env,
)

logger = logging.getLogger("insertion_comparison")

PROMPTS = {f"tcfmp_p{i}": f"P{i}" for i in range(1, 5)}  # method -> the env's prompt name
METHODS = (*PROMPTS, "fmp", "sfp", "diffusion")
TASK_CONFIG = REPO_ROOT / "configs/insertion_state_cpu.json"
SFP_HIDDEN_DIMS = [512, 512, 512]
DATA_EPISODES = 200
DATA_SEED = 0  # the generator's first seed; attempt i uses DATA_SEED + i
DEFAULT_CHECKPOINTS, DEFAULT_EVAL_EPISODES = 5, 50
QUICK = {**QUICK_COMMON, "data_episodes": 3, "max_episode_steps": 30}


def task_defaults() -> dict:
    """Widths, batch size, steps and horizons of the TC-FMP config: what every method gets."""
    cfg = json.loads(TASK_CONFIG.read_text())
    policy = cfg["policy"]
    return {
        "down_dims": list(policy["down_dims"]),
        "batch_size": int(cfg["batch_size"]),
        "steps": int(cfg["steps"]),
        "horizons": {k: int(policy[k]) for k in ("n_obs_steps", "horizon", "n_action_steps")},
        "noise_temperature": float(policy.get("noise_temperature", 1.0)),
    }


def dataset_variant(method: str) -> str:
    """Which derived dataset a method trains on."""
    if method in PROMPTS:
        return "base" if PROMPTS[method] == "P1" else PROMPTS[method].lower()
    return "dp" if method == "diffusion" else "base"


def ensure_datasets(data_root: Path, noise: str, episodes: int) -> dict:
    """Record the demonstrations for `noise` once and derive the variants; return the generation record
    {"root", "seeds": [first, last], "kept", "discarded", ...} and the variant roots.

    Recorded into a temporary sibling and renamed (`generate` is atomic), so an interrupted run leaves
    no half-written cache; variants are derived on first use, atomically too.
    """
    from lerobot_tcfmp.data.dataset_variants import derive_dataset
    from lerobot_tcfmp.data.insertion_demos import DEMO_FORMAT, generate

    name = f"insertion_{noise}" if episodes == DATA_EPISODES else f"insertion_{noise}_{episodes}ep"
    folder = (data_root / name).resolve()
    base, record_path = folder / "base", folder / "generation.json"
    stale = record_path.is_file() and json.loads(record_path.read_text()).get("format") != DEMO_FORMAT
    if stale:  # recorded by an older generator (e.g. unclipped actions): record again, variants included
        logger.info("%s holds demonstrations of another format than %d: recording them again", folder, DEMO_FORMAT)
        shutil.rmtree(folder)
    if not record_path.is_file():
        shutil.rmtree(base, ignore_errors=True)
        logger.info("Recording %d expert demonstrations (noise %s) -> %s", episodes, noise, base)
        summary = generate(
            base, f"local/{name}", episodes=episodes, noise=noise, instruction="P1", seed=DATA_SEED, progress=False
        )
        record = {
            "command": f"tcfmp-generate-insertion --root {base} --episodes {episodes} --noise {noise} "
            f"--instruction P1 --seed {DATA_SEED}",
            "seeds": [DATA_SEED, DATA_SEED + summary["attempts"] - 1],
            **summary,
        }
        write_json_atomic(record_path, record)
    record = json.loads(record_path.read_text())
    roots = {"base": base}
    for variant in ("p2", "p3", "p4", "dp"):
        roots[variant] = folder / variant
        if not (roots[variant] / "meta" / "info.json").is_file():
            shutil.rmtree(roots[variant], ignore_errors=True)
            if variant == "dp":
                derive_dataset(base, roots[variant], state_as_environment_state=True)
            else:
                derive_dataset(base, roots[variant], task=PROMPT_TEXTS[variant.upper()])
    return {"record": record, "roots": roots, "repo_id": f"local/{name}"}


def check_seeds_disjoint(generation_seeds: list[int], eval_seeds: list[int]) -> None:
    first, last = generation_seeds
    used = [s for s in eval_seeds if first <= s <= last]
    if used:
        raise RuntimeError(
            f"evaluation seeds {used[:5]}... were used to record the demonstrations "
            f"(seeds {first}-{last}): pick --eval-start-seed above {last}"
        )


def make_env_config(noise: str, method: str, episode_length: int):
    """The insertion env exactly as `lerobot-eval --env.type=bimanual_insertion --env.noise=...` builds it."""
    from lerobot_tcfmp.envs.configs import BimanualInsertionEnvConfig

    return BimanualInsertionEnvConfig(
        noise=noise,
        obs_type="environment_state_agent_pos" if method == "diffusion" else "state",
        instruction=PROMPTS.get(method, "P1"),
        episode_length=episode_length,
    )


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        description=__doc__.split("\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--task", default="insertion", choices=["insertion"], help="the task (only insertion here)")
    p.add_argument("--method", required=True, choices=METHODS)
    p.add_argument("--noise", required=True, choices=NOISES)
    p.add_argument("--seed", required=True, type=int, help="training seed (eval seeds are fixed)")
    p.add_argument("--steps", type=int, default=None, help="training steps (default: the config's)")
    p.add_argument(
        "--checkpoints", type=int, default=None, help=f"evenly spaced checkpoints (default {DEFAULT_CHECKPOINTS})"
    )
    p.add_argument(
        "--episodes", type=int, default=None, help=f"eval episodes per checkpoint (default {DEFAULT_EVAL_EPISODES})"
    )
    p.add_argument("--batch-size", type=int, default=None, help="training batch (default: the config's)")
    p.add_argument("--down-dims", type=int, nargs="+", default=None, help="U-Net widths for every method")
    p.add_argument(
        "--horizons",
        type=int,
        nargs=3,
        metavar=("H_O", "H_P", "H_A"),
        default=None,
        help="n_obs_steps, horizon, n_action_steps for every method (default: the config's)",
    )
    p.add_argument(
        "--noise-temperature",
        type=float,
        default=None,
        help="TC-FMP/FMP: scale of the sampler's starting noise (default: the config's; 0 = from the mean)",
    )
    p.add_argument(
        "--lr",
        type=float,
        default=None,
        help="peak learning rate (default: Table II's, benchmarks/comparison_protocol.py: the config's, every method)",
    )
    p.add_argument(
        "--ema-decay",
        type=float,
        default=None,
        help="TC-FMP/FMP: train with an EMA of the weights at this decay, used for every evaluation (default: off)",
    )
    p.add_argument(
        "--episode-clock",
        action="store_true",
        help=f"TC-FMP/FMP: condition on the time since the episode's reset (--policy.episode_clock_fps={FPS})",
    )
    p.add_argument(
        "--guidance-scale", type=float, default=None, help="TC-FMP: guidance w at evaluation (default: the config's)"
    )
    p.add_argument(
        "--data-episodes", type=int, default=None, help=f"demonstrations to record (default {DATA_EPISODES})"
    )
    p.add_argument(
        "--diffusion-inference-steps",
        type=int,
        default=None,
        help=f"diffusion only: sample with DDIM in N steps; 0 = DDPM-100 (default: Table II's DDIM-"
        f"{TABLE_DIFFUSION_STEPS}, benchmarks/comparison_protocol.py)",
    )
    p.add_argument(
        "--train-data",
        type=Path,
        default=None,
        help="tcfmp_p1/fmp: train on this dataset (insertion_dagger.py's merged one) instead of the demos",
    )
    p.add_argument("--eval-batch-size", type=int, default=EVAL_BATCH_SIZE, help="envs stepped together (default 10)")
    p.add_argument("--eval-start-seed", type=int, default=EVAL_START_SEED)
    p.add_argument("--device", default="cpu")
    p.add_argument("--quick", action="store_true", help=f"smoke-test budget {QUICK}; result flagged quick")
    p.add_argument("--data-root", type=Path, default=REPO_ROOT / "outputs/bench_data")
    p.add_argument(
        "--work-dir",
        type=Path,
        default=None,
        help="training runs go here (default outputs/bench_runs; with --quick <out>/_work)",
    )
    p.add_argument("--out", type=Path, default=REPO_ROOT / "benchmarks/results")
    p.add_argument("--delete-checkpoints", action="store_true", help="delete the checkpoints once evaluated")
    add_resume_flag(p)
    return p


def run(args: argparse.Namespace) -> Path:
    defaults, quick = task_defaults(), args.quick
    if args.method == "diffusion" and not quick:  # Table II's sampler unless asked (0: DDPM-100)
        steps = TABLE_DIFFUSION_STEPS if args.diffusion_inference_steps is None else args.diffusion_inference_steps
        args.diffusion_inference_steps = steps or None
    budget = run_budget(args, defaults, QUICK, DEFAULT_CHECKPOINTS, DEFAULT_EVAL_EPISODES)
    n_ckpt, episodes = budget["checkpoints"], budget["episodes"]
    down_dims, diff_steps = budget["down_dims"], budget["diffusion_inference_steps"]
    data_episodes = args.data_episodes or (QUICK["data_episodes"] if quick else DATA_EPISODES)
    episode_length = QUICK["max_episode_steps"] if quick else EPISODE_LENGTH
    sfp_hidden = QUICK["sfp_hidden_dims"] if quick else SFP_HIDDEN_DIMS
    eval_seeds = list(range(args.eval_start_seed, args.eval_start_seed + episodes))
    horizons = dict(defaults["horizons"])
    if args.horizons is not None:
        horizons = dict(zip(("n_obs_steps", "horizon", "n_action_steps"), args.horizons, strict=True))
    flow_method = args.method in PROMPTS or args.method == "fmp"
    if args.ema_decay is not None and not (flow_method and 0.0 < args.ema_decay < 1.0):
        raise SystemExit("--ema-decay applies to the TC-FMP/FMP methods only and must be in (0, 1)")
    if args.noise_temperature is not None and not flow_method:
        raise SystemExit("--noise-temperature applies to the TC-FMP/FMP methods (tcfmp_p1..p4, fmp) only")
    if args.lr is not None and not args.lr > 0:
        raise SystemExit(f"--lr must be > 0, got {args.lr}")
    if args.episode_clock and not flow_method:
        raise SystemExit("--episode-clock applies to the TC-FMP/FMP methods (tcfmp_p1..p4, fmp) only")
    if args.guidance_scale is not None and args.method not in PROMPTS:
        raise SystemExit("--guidance-scale applies to the TC-FMP methods (tcfmp_p1..p4) only")

    data = ensure_datasets(args.data_root, args.noise, data_episodes)
    check_seeds_disjoint(data["record"]["seeds"], eval_seeds)
    dataset_root, repo_id = data["roots"][dataset_variant(args.method)], data["repo_id"]
    train_data = None
    if args.train_data is not None:
        if dataset_variant(args.method) != "base":
            raise SystemExit("--train-data holds the P1 demonstrations' features and task: use it with tcfmp_p1 or fmp")
        if not (args.train_data / "meta" / "info.json").is_file():
            raise SystemExit(f"--train-data {args.train_data} is not a LeRobotDataset (no meta/info.json)")
        dataset_root, repo_id = args.train_data.resolve(), f"local/{args.train_data.name}"
        info = json.loads((dataset_root / "meta" / "info.json").read_text())
        train_data = {"root": str(dataset_root), "episodes": info["total_episodes"], "frames": info["total_frames"]}

    name = run_name(args.seed)
    result_path = args.out / "insertion" / args.noise / args.method / f"{name}.json"
    work_dir = args.work_dir or (args.out / "_work" if quick else REPO_ROOT / "outputs/bench_runs")
    train_dir = (work_dir / "insertion" / args.noise / args.method / name).resolve()
    flags = policy_flags(
        args.method,
        TASK_CONFIG,
        down_dims,
        horizons,
        diff_steps,
        sfp_hidden,
        crop_shape=None,
        instruction=None,
        sfp_start_from_state=False,
    )
    if flow_method:  # the config file holds TC-FMP's horizons; the flags override it
        flags += horizon_flags(horizons) if args.horizons is not None else []
        flags += [] if args.noise_temperature is None else [f"--policy.noise_temperature={args.noise_temperature}"]
        flags += [] if args.ema_decay is None else ["--policy.use_ema=true", f"--policy.ema_decay={args.ema_decay}"]
        flags += [] if args.guidance_scale is None else [f"--policy.guidance_scale={args.guidance_scale}"]
        flags += [f"--policy.episode_clock_fps={FPS}"] if args.episode_clock else []
    # every method's optimiser preset reads it; by default Table II's, the same for all (comparison_protocol)
    lr = table_lr(args.method, load_config(TASK_CONFIG)) if args.lr is None else args.lr
    flags.append(f"--policy.optimizer_lr={lr}")
    train_cmd = [
        *tcfmp_train_command(),
        *flags,
        f"--dataset.repo_id={repo_id}",
        f"--dataset.root={dataset_root}",
        f"--output_dir={train_dir}",
        f"--job_name={args.method}_insertion_{args.noise}_seed{args.seed}",
        *budget_flags(budget, args.seed, args.device),
    ]
    env_cfg = make_env_config(args.noise, args.method, episode_length)
    instruction = PROMPT_TEXTS[PROMPTS[args.method]] if args.method in PROMPTS else None
    result = {
        **result_header(args, "insertion_comparison", "benchmarks/insertion_comparison.py", budget),
        "task": "insertion",
        "noise": args.noise,
        "mode": "state",
        "horizons": horizons,
        "episode_clock_fps": FPS if args.episode_clock else None,
        "noise_temperature": (
            (args.noise_temperature if args.noise_temperature is not None else defaults["noise_temperature"])
            if flow_method
            else None
        ),
        "instruction": instruction,
        "data": {
            "dataset_root": str(dataset_root),
            "variant": "train_data" if train_data else dataset_variant(args.method),
            "episodes": data["record"]["kept"],
            "generation": data["record"],
            "description": f"scripted expert demonstrations, noise {args.noise}, state only (36-D agent_pos)",
            "train_data": train_data,
        },
        "eval": {
            "env": "lerobot_tcfmp/BimanualInsertion-v0 via lerobot.envs (SyncVectorEnv)",
            "env_config": {
                "type": "bimanual_insertion",
                "noise": args.noise,
                "obs_type": env_cfg.obs_type,
                "instruction": env_cfg.task_description,
                "episode_length": episode_length,
            },
            "episodes_per_checkpoint": episodes,
            "batch_size": min(args.eval_batch_size, episodes),
            "start_seed": args.eval_start_seed,
            "seeds": eval_seeds,
            "max_episode_steps": episode_length,
            "code": "lerobot.scripts.lerobot_eval.eval_policy_all (in-process), max_episodes_rendered=0",
        },
        "created_utc": name.rsplit("_", 1)[1],
    }

    def evaluate(model_dir: Path) -> dict:
        return evaluate_in_env(
            model_dir,
            env_cfg,
            n_episodes=episodes,
            batch_size=args.eval_batch_size,
            start_seed=args.eval_start_seed,
            device=args.device,
        )

    return train_and_evaluate(
        train_cmd, train_dir, n_ckpt, result, result_path, evaluate, args.delete_checkpoints, args.resume
    )


def main(argv: list[str] | None = None) -> int:
    return runner_main(build_parser, run, argv)


if __name__ == "__main__":
    raise SystemExit(main())
