"""Table II's protocol: the settings a bimanual insertion run must have to be one of Table II's rows.

One rule for the three places that need it: the runner's defaults (`insertion_comparison.py`), the report's
filter (`report_insertion.py`: other runs are listed apart, never averaged with the table) and the sweep's
skip rule (`sweep.sh`: a finished run with other settings is run again). Stdlib only, so the sweep can call it
with any Python:

    python3 benchmarks/table2_protocol.py RESULT.json [--steps N] [--checkpoints K] [--any-horizons]
        # exit 0: the run has Table II's settings; 1: it does not

The settings, from `configs/insertion_state_cpu.json` unless said: training steps and horizons (every
method); the peak learning rate (every method: the config's, see `BASELINE_LR`); TC-FMP/FMP's sampler
(the config's noise temperature and EMA); Diffusion Policy's DDIM-`TABLE_DIFFUSION_STEPS` sampler and its
`observation.environment_state` normalisation (min/max; LeRobot's default mapping leaves it raw).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

TASK_CONFIG = Path(__file__).resolve().parent.parent / "configs/insertion_state_cpu.json"
HORIZON_KEYS = ("n_obs_steps", "horizon", "n_action_steps")
FLOW_METHODS = ("tcfmp_p1", "tcfmp_p2", "tcfmp_p3", "tcfmp_p4", "fmp")
# Diffusion Policy samples with DDIM in this many steps (DDPM-100 does not fit the CPU sweep).
TABLE_DIFFUSION_STEPS = 10
# The baselines' peak learning rate; None = the config's (the flow methods'), so every method trains with the
# same optimiser schedule. LeRobot's presets (1e-4 for diffusion, ours for SFP) were set for runs of 100k+
# steps; at this budget they left both below the do-nothing policy (docs/bimanual_insertion.md, "Baseline
# settings").
BASELINE_LR: dict[str, float | None] = {"sfp": None, "diffusion": None}


def load_config(path: Path = TASK_CONFIG) -> dict:
    return json.loads(Path(path).read_text())


def table_lr(method: str, config: dict) -> float:
    """The peak learning rate of `method`'s Table II runs."""
    lr = BASELINE_LR.get(method)
    return float(config["policy"]["optimizer_lr"] if lr is None else lr)


def table_key(method: str, config: dict) -> dict:
    """What a Table II run of `method` must have recorded (compare with `run_key`)."""
    policy = config["policy"]
    key = {
        "steps": int(config["steps"]),
        "horizons": {k: int(policy[k]) for k in HORIZON_KEYS},
        "lr": table_lr(method, config),
    }
    if method in FLOW_METHODS:
        ema = float(policy["ema_decay"]) if policy.get("use_ema") else None
        key["sampler"] = ("flow", float(policy.get("noise_temperature", 1.0)), ema)
    elif method == "diffusion":
        key["sampler"] = ("diffusion", TABLE_DIFFUSION_STEPS, "MIN_MAX")
    else:
        key["sampler"] = (method,)
    return key


def run_key(run: dict) -> dict:
    """The `table_key` fields as a result file recorded them."""
    cfg = run.get("policy_config") or {}
    lr = (run.get("optimizer") or {}).get("lr", cfg.get("optimizer_lr"))
    key = {
        "steps": int(run["steps"]),
        "horizons": {k: int(run["horizons"][k]) for k in HORIZON_KEYS},
        "lr": None if lr is None else float(lr),
    }
    method = run["method"]
    if method in FLOW_METHODS:
        temperature = run.get("noise_temperature")
        temperature = float(cfg.get("noise_temperature", 1.0) if temperature is None else temperature)
        key["sampler"] = ("flow", temperature, float(cfg["ema_decay"]) if cfg.get("use_ema") else None)
    elif method == "diffusion":
        env_norm = (cfg.get("normalization_mapping") or {}).get("ENV", "IDENTITY")
        key["sampler"] = ("diffusion", run.get("diffusion_inference_steps"), env_norm)
    else:
        key["sampler"] = (method,)
    return key


def differences(run: dict, config: dict, *, steps: int | None = None, any_horizons: bool = False) -> list[str]:
    """The fields in which `run` differs from Table II's protocol (empty: it is a Table II run). `steps`
    replaces the config's step count; `any_horizons` accepts other horizons (a sweep that sets them)."""
    want, have = table_key(run["method"], config), run_key(run)
    if steps is not None:
        want["steps"] = int(steps)
    if any_horizons:
        want["horizons"] = have["horizons"]
    out = []
    for field, value in want.items():
        got = have[field]
        same = got is not None and math.isclose(got, value) if field == "lr" else got == value
        if not same:
            out.append(f"{field}: {got!r}, Table II {value!r}")
    return out


def in_table(run: dict, config: dict) -> bool:
    return not differences(run, config)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("result", type=Path)
    p.add_argument("--config", type=Path, default=TASK_CONFIG)
    p.add_argument("--steps", type=int, default=None, help="the sweep's step count (default: the config's)")
    p.add_argument("--checkpoints", type=int, default=None, help="the sweep's checkpoint count")
    p.add_argument("--any-horizons", action="store_true", help="accept other horizons (the sweep sets them)")
    args = p.parse_args(argv)
    run = json.loads(args.result.read_text())
    if not run.get("complete", True):
        return 1
    why = differences(run, load_config(args.config), steps=args.steps, any_horizons=args.any_horizons)
    if args.checkpoints is not None and run.get("n_checkpoints") != args.checkpoints:
        why.append(f"checkpoints: {run.get('n_checkpoints')!r}, sweep {args.checkpoints!r}")
    for line in why:
        print(f"[table2_protocol] {args.result.name}: {line}", file=sys.stderr)
    return 1 if why else 0


if __name__ == "__main__":
    raise SystemExit(main())
