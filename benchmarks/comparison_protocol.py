"""The comparisons' protocol: the settings a run must have to be a row of Table I (PushT) or Table II (insertion).

One rule for the places that need it: the runners' defaults (`pusht_comparison.py`, `insertion_comparison.py`),
the reports' filters (runs with other settings are listed apart, never averaged with the tables) and the sweep's
skip rule (`sweep.sh`: a finished run with other settings is run again). Stdlib only, so the sweep can call it
with any Python:

    python3 benchmarks/comparison_protocol.py RESULT.json --config CONFIG [--steps N] [--batch-size B]
        [--checkpoints K] [--episodes E] [--diffusion-steps N|none]
        # exit 0: the run has the protocol's settings; 1: it does not (the differences on stderr)

The settings, read from the task's config (`configs/pusht_state_cpu.json`, `configs/insertion_state_cpu.json`):
training steps, batch size and U-Net widths, the same peak learning rate for every method (the config's,
`BASELINE_LR`), Diffusion Policy's `observation.environment_state` normalisation (min/max; LeRobot's default
mapping leaves it raw); for the insertion task also the horizons, TC-FMP/FMP's sampler (the config's solver,
steps, noise temperature, EMA and guidance scale), SFP's first chunk from the dataset's mean action, Diffusion
Policy's DDIM-`TABLE_DIFFUSION_STEPS`, the paper's setting (the demonstrations alone, no episode clock), the
demonstrations (`TABLE_DEMOS`) and the evaluation (`TABLE_EVALUATION`: checkpoints, rollouts per checkpoint,
episode length; first seed `EVAL_START_SEED`). PushT's sweeps choose their checkpoints and rollouts
(`--checkpoints`, `--episodes`).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
INSERTION_CONFIG = REPO / "configs/insertion_state_cpu.json"
HORIZON_KEYS = ("n_obs_steps", "horizon", "n_action_steps")
FLOW_METHODS = ("tcfmp_p1", "tcfmp_p2", "tcfmp_p3", "tcfmp_p4", "fmp")
# Table II's Diffusion Policy samples with DDIM in this many steps (DDPM-100 does not fit the CPU sweep).
TABLE_DIFFUSION_STEPS = 10
# The baselines' peak learning rate; None = the config's (the flow methods'), so every method trains at the
# same peak learning rate. LeRobot's diffusion preset (1e-4) and SFP's (1e-4, RecedingHorizonConfig's) were
# set for runs of 100k+ steps, not these budgets (docs/bimanual_insertion.md, "Baseline settings").
BASELINE_LR: dict[str, float | None] = {"sfp": None, "diffusion": None}
# The insertion runs' first evaluation seed (lerobot_tcfmp.rollout.evaluate.EVAL_START_SEED).
EVAL_START_SEED = 100000
# Table II's evaluation: evenly spaced checkpoints, rollouts per checkpoint, episode length (the env's 300 steps,
# 6 s at 50 Hz); insertion_comparison.py's defaults.
TABLE_EVALUATION = {"checkpoints": 5, "episodes": 50, "max_episode_steps": 300}
# Table II's demonstrations: the generator's format (lerobot_tcfmp.data.insertion_demos.DEMO_FORMAT) and count.
TABLE_DEMOS = {"format": 2, "episodes": 200}
_UNSET = object()


def load_config(path: Path = INSERTION_CONFIG) -> dict:
    return json.loads(Path(path).read_text())


def table_lr(method: str, config: dict) -> float:
    """The peak learning rate of `method`'s comparison runs."""
    lr = BASELINE_LR.get(method)
    return float(config["policy"]["optimizer_lr"] if lr is None else lr)


def run_task(run: dict) -> str:
    """The comparison a result file belongs to (PushT's files predate the `task` field)."""
    return run.get("task") or "pusht"


def table_key(method: str, config: dict, task: str, diffusion_steps=_UNSET) -> dict:
    """What a comparison run of `method` must have recorded (compare with `run_key`). `diffusion_steps`:
    Diffusion Policy's DDIM steps (None: DDPM-100); by default Table II's for the insertion task and no
    condition for PushT, whose table names each run's sampler."""
    policy = config["policy"]
    key: dict = {
        "steps": int(config["steps"]),
        "batch_size": int(config["batch_size"]),
        "lr": table_lr(method, config),
    }
    if method != "sfp":  # SFP's network is an MLP (its own hidden_dims)
        key["down_dims"] = [int(d) for d in policy["down_dims"]]
    if method == "diffusion":
        key["environment_state"] = "MIN_MAX"
    if task == "insertion":
        key["horizons"] = {k: int(policy[k]) for k in HORIZON_KEYS}
        key["setting"] = {"train_data": None, "episode_clock_fps": None, "eval_start_seed": EVAL_START_SEED}
        key["evaluation"] = dict(TABLE_EVALUATION)
        key["demos"] = dict(TABLE_DEMOS)
        if method in FLOW_METHODS:
            ema = float(policy["ema_decay"]) if policy.get("use_ema") else None
            w = float(policy["guidance_scale"]) if method != "fmp" else None
            solver = (policy["solver"], int(policy["num_inference_steps"]))
            key["sampler"] = ("flow", float(policy.get("noise_temperature", 1.0)), ema, w, *solver)
        elif method == "sfp":  # delta actions: the first chunk starts at the dataset's mean action
            key["sampler"] = ("sfp", "mean action")
        if diffusion_steps is _UNSET:
            diffusion_steps = TABLE_DIFFUSION_STEPS
    if method == "diffusion" and diffusion_steps is not _UNSET:
        key["sampler"] = ("diffusion", diffusion_steps)
    return key


def run_key(run: dict) -> dict:
    """The `table_key` fields as a result file recorded them (absent ones as None)."""
    cfg = run.get("policy_config") or {}
    lr = (run.get("optimizer") or {}).get("lr", cfg.get("optimizer_lr"))
    method = run["method"]
    key: dict = {
        "steps": int(run["steps"]),
        "batch_size": run.get("batch_size"),
        "lr": None if lr is None else float(lr),
        "down_dims": run.get("down_dims", cfg.get("down_dims")),
    }
    if method == "diffusion":
        key["environment_state"] = (cfg.get("normalization_mapping") or {}).get("ENV", "IDENTITY")
    if run.get("horizons"):
        key["horizons"] = {k: int(run["horizons"][k]) for k in HORIZON_KEYS}
    data, evaluation = run.get("data") or {}, run.get("eval") or {}
    key["setting"] = {
        "train_data": data.get("train_data"),
        "episode_clock_fps": run.get("episode_clock_fps"),
        "eval_start_seed": evaluation.get("start_seed"),
    }
    key["evaluation"] = {
        "checkpoints": run.get("n_checkpoints"),
        "episodes": evaluation.get("episodes_per_checkpoint"),
        "max_episode_steps": evaluation.get("max_episode_steps"),
    }
    key["demos"] = {"format": (data.get("generation") or {}).get("format", 1), "episodes": data.get("episodes")}
    if method in FLOW_METHODS:
        temperature = run.get("noise_temperature")
        temperature = float(cfg.get("noise_temperature", 1.0) if temperature is None else temperature)
        ema = float(cfg["ema_decay"]) if cfg.get("use_ema") else None
        w = None if method == "fmp" or cfg.get("guidance_scale") is None else float(cfg["guidance_scale"])
        steps = cfg.get("num_inference_steps")
        key["sampler"] = ("flow", temperature, ema, w, cfg.get("solver"), None if steps is None else int(steps))
    elif method == "diffusion":
        key["sampler"] = ("diffusion", run.get("diffusion_inference_steps"))
    elif method == "sfp":  # where its first chunk starts (`start_action` came with commit 28a8998)
        start = "state" if cfg.get("start_from_state", True) else "zero"
        key["sampler"] = ("sfp", "mean action" if start == "zero" and cfg.get("start_action") else start)
    else:
        key["sampler"] = (method,)
    return key


def differences(
    run: dict,
    config: dict,
    *,
    steps: int | None = None,
    batch_size: int | None = None,
    checkpoints: int | None = None,
    episodes: int | None = None,
    diffusion_steps=_UNSET,
) -> list[str]:
    """The fields in which `run` differs from the protocol (empty: it is a comparison run), each as
    "field: recorded, protocol wanted". `steps`, `batch_size`, `checkpoints`, `episodes` replace the
    protocol's (a sweep's budget; PushT's protocol fixes no checkpoints or rollouts, so there they add one)."""
    want = table_key(run["method"], config, run_task(run), diffusion_steps)
    have = run_key(run)
    if steps is not None:
        want["steps"] = int(steps)
    if batch_size is not None:
        want["batch_size"] = int(batch_size)
    if checkpoints is not None or episodes is not None:
        want["evaluation"] = dict(want.get("evaluation") or {})
        for field, value in (("checkpoints", checkpoints), ("episodes", episodes)):
            if value is not None:
                want["evaluation"][field] = int(value)
        have["evaluation"] = {k: have["evaluation"].get(k) for k in want["evaluation"]}
    out = []
    for field, value in want.items():
        got = have.get(field)
        same = got is not None and math.isclose(got, value) if field == "lr" else got == value
        if not same:
            out.append(f"{field}: {got!r}, protocol {value!r}")
    return out


def in_table(run: dict, config: dict) -> bool:
    return not differences(run, config)


def _diffusion_steps(text: str) -> int | None:
    return None if text.lower() in ("none", "") else int(text)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("result", type=Path)
    p.add_argument("--config", type=Path, default=INSERTION_CONFIG, help="the task's config (default: insertion)")
    p.add_argument("--steps", type=int, default=None, help="the sweep's step count (default: the config's)")
    p.add_argument("--batch-size", type=int, default=None, help="the sweep's batch size (default: the config's)")
    p.add_argument("--checkpoints", type=int, default=None, help="the sweep's checkpoint count")
    p.add_argument("--episodes", type=int, default=None, help="the sweep's rollouts per checkpoint")
    p.add_argument(
        "--diffusion-steps",
        type=_diffusion_steps,
        default=_UNSET,
        help="Diffusion Policy's DDIM steps ('none': DDPM-100; default: the protocol's)",
    )
    args = p.parse_args(argv)
    run = json.loads(args.result.read_text())
    if not run.get("complete", True):
        return 1
    config = load_config(args.config)
    why = differences(
        run,
        config,
        steps=args.steps,
        batch_size=args.batch_size,
        checkpoints=args.checkpoints,
        episodes=args.episodes,
        diffusion_steps=args.diffusion_steps,
    )
    for line in why:
        print(f"[comparison_protocol] {args.result.name}: {line}", file=sys.stderr)
    return 1 if why else 0


if __name__ == "__main__":
    raise SystemExit(main())
