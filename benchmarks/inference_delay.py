"""Acting while thinking (issue 46): PushT when the env advances `d` control steps during each chunk's inference.

A real robot does not stop while the policy computes its next chunk. Here that is simulated exactly, not by wall
clock: the policy plans every H_a steps from the observation at that step, and the chunk "arrives" d steps
later; meanwhile the robot runs the previous chunk's next d actions. Execution modes:

- `sync` (d = 0): the env waits for every chunk (the receding horizon of `select_action`; the upper bound);
- `naive`: after d steps, switch to the new chunk at its index d (the actions for the steps already gone are
  dropped): asynchronous chunk switching without any care for the seam;
- `rtc`: the same switch, the new chunk planned knowing the previous chunk's leftover: for a policy trained
  with `--policy.rtc_prefix_max_delay` (`lerobot_tcfmp.flow.action_prefix`) conditioned on its first d actions
  (`rtc_method` "action_prefix" in the result; the guidance settings below are then unused), otherwise
  sampled with Real-Time Chunking's inpainting guidance
  (`lerobot_tcfmp.flow.inpainting`): the previous chunk's leftover is its prefix, the d actions that run
  meanwhile weighted fully, the rest of the leftover (execution horizon) with LeRobot's LINEAR ramp, maximum
  guidance weight 10 (LeRobot's `RTCConfig` defaults; `--rtc-schedule`, `--rtc-max-guidance-weight` change them,
  to be chosen on the validation seeds, `--start-seed 200000`), or with `--rtc-inpainting replacement` the prefix
  moved on its straight path to the leftover instead (`--policy.rtc_inpainting`; no guidance weight).

Every episode's first chunk is planned with the robot at rest (synchronous). d <= H_p - H_o + 1 - H_a (7 for the
main job's 16 / 2 / 8). `--n-action-steps` plans every H_a steps instead of the checkpoint's H_a, in every mode (a
deployment setting: with H_a = d the next chunk is asked for as soon as the last one arrives). The rollouts go
through LeRobot's own eval code (`lerobot_tcfmp.rollout.evaluate`), the policy's `select_action` replaced by
`DelayedChunks.select_action` on the loaded instance, so the metrics are lerobot-eval's. Also timed: one chunk at
batch 1 with and without RTC's guidance (its per-chunk cost).

    python benchmarks/inference_delay.py --checkpoint outputs/.../pretrained_model --name state_seed0
    python benchmarks/inference_delay.py --checkpoint ... --name quick --delays 0 2 --episodes 2 --episode-length 20

Writes `<out>/inference_delay/<name>.json` when every cell is done; `<name>.partial.json` holds the finished cells
meanwhile (written atomically after each), and a rerun skips them; a later command that adds cells (another
delay) is recorded in the file's `extended_by`, with the cells it added.
"""

from __future__ import annotations

import offline_env  # noqa: F401  (first: offline, no wandb, quiet tqdm)

import argparse
import json
import logging
import statistics
import sys
import time
import types
from collections import deque
from datetime import UTC, datetime
from pathlib import Path

import torch

from lerobot_tcfmp.benchmarking.provenance import REPO_ROOT, git_info, machine_info
from lerobot_tcfmp.benchmarking.pusht import PUSHT_EPISODE_LENGTH, make_pusht_env_config
from lerobot_tcfmp.files import finish_partial, write_json_atomic
from lerobot_tcfmp.flow.inpainting import INPAINTING_METHODS, SCHEDULES
from lerobot_tcfmp.rollout.evaluate import EVAL_BATCH_SIZE, EVAL_START_SEED, evaluate_in_env

logger = logging.getLogger("inference_delay")

MODES = ("sync", "naive", "rtc")
DEFAULT_DELAYS = (0, 1, 2, 4)
TASK = "task"


class DelayedChunks:
    """A TC-FMP policy's chunks executed as if each took `delay` control steps to compute (module docstring).

    `attach(policy)` replaces the loaded policy's `select_action` and `reset` on the instance (LeRobot's eval
    loop needs the `PreTrainedPolicy` itself); `select_action` takes the pre-processed step (B, ...) and returns
    the normalised action (B, A), as the policy's own does.
    """

    def __init__(self, policy, delay: int, mode: str, rtc: dict | None = None, n_action_steps: int | None = None):
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        cfg = policy.config
        if n_action_steps is not None:  # another execution horizon than the checkpoint's (inference only)
            if not 1 <= n_action_steps <= policy.executable_steps:
                raise ValueError(
                    f"n_action_steps {n_action_steps} must be in [1, H_p - H_o + 1 = {policy.executable_steps}]"
                )
            cfg.n_action_steps = n_action_steps
        self.policy, self.delay, self.mode = policy, delay, mode
        self.n_obs_steps, self.n_action_steps = cfg.n_obs_steps, cfg.n_action_steps
        spare = policy.executable_steps - cfg.n_action_steps
        if mode == "sync" and delay != 0:
            raise ValueError("mode 'sync' is d = 0: the env waits for every chunk")
        if not 0 <= delay <= spare:
            raise ValueError(
                f"delay {delay} must be in [0, {spare}]: the previous chunk has H_p - H_o + 1 - H_a = {spare} actions "
                "left to run while the next one is computed"
            )
        if rtc is not None:  # the RTC settings the policy reads, as LeRobot's rollout sets its RTCConfig
            rtc = dict(rtc)
            policy.config.rtc_inpainting = rtc.pop("inpainting", "guidance")  # TC-FMP's own field
            policy.config.rtc_config = types.SimpleNamespace(**rtc)
        self._policy_reset = policy.reset
        self.reset()

    def attach(self) -> None:
        self.policy.select_action = types.MethodType(lambda _, batch, **kw: self.select_action(batch), self.policy)
        self.policy.reset = types.MethodType(lambda _: self.reset(), self.policy)

    def reset(self) -> None:
        self._policy_reset()
        self.history: deque[dict] = deque(maxlen=self.n_obs_steps)
        self.step = 0
        self.chunk: torch.Tensor | None = None  # (B, H_p - H_o + 1, A), index 0 = the step it was planned at
        self.index = 0  # the next action of `chunk`
        self.pending: torch.Tensor | None = None  # the chunk being computed
        self.switch_at = -1

    @torch.no_grad()
    def select_action(self, batch: dict) -> torch.Tensor:
        step = {k: v for k, v in batch.items() if k.startswith("observation.") and isinstance(v, torch.Tensor)}
        while len(self.history) < self.n_obs_steps - 1:  # the first observation fills the history, as LeRobot's
            self.history.append(step)
        self.history.append(step)
        # switch first: with H_a = d the chunk that arrives now is the one the next plan's leftover comes from
        if self.pending is not None and self.step == self.switch_at:
            self.chunk, self.index, self.pending = self.pending, self.delay, None
        if self.step % self.n_action_steps == 0:
            stacked = {k: torch.stack([h[k] for h in self.history], dim=1) for k in step}  # (B, S, ...)
            if TASK in batch:
                stacked[TASK] = batch[TASK]
            if self.chunk is None or self.delay == 0:
                self.chunk, self.index = self.policy.predict_action_chunk(stacked), 0
            else:
                leftover = self.chunk[:, self.index :]  # the previous chunk from this step on
                rtc = {"inference_delay": self.delay, "prev_chunk_left_over": leftover} if self.mode == "rtc" else {}
                self.pending, self.switch_at = self.policy.predict_action_chunk(stacked, **rtc), self.step + self.delay
        action = self.chunk[:, self.index]
        self.index += 1
        self.step += 1
        return action


def cells(delays: list[int]) -> list[tuple[int, str]]:
    """(delay, mode) of every cell: sync at d = 0, naive and rtc at each d > 0."""
    return [(d, m) for d in delays for m in (("sync",) if d == 0 else ("naive", "rtc"))]


def chunk_latency(pretrained_dir: Path, n_chunks: int, warmup: int = 3, inpainting: str = "guidance") -> dict:
    """Median ms of one chunk at batch 1 (random observation, the checkpoint's sampler) without and with RTC's
    guidance (a leftover of H_p - H_o + 1 - H_a actions, d = 2), interleaved, on this machine's CPU."""
    from lerobot.policies.factory import get_policy_class
    from lerobot.utils.import_utils import register_third_party_plugins

    register_third_party_plugins()
    from lerobot.configs.policies import PreTrainedConfig

    cfg = PreTrainedConfig.from_pretrained(pretrained_dir)
    cfg.rtc_inpainting = inpainting
    policy = get_policy_class(cfg.type).from_pretrained(pretrained_dir, config=cfg).eval()
    s = cfg.n_obs_steps
    batch = {k: torch.rand(1, s, *f.shape) * 2 - 1 for k, f in cfg.input_features.items()}
    batch[TASK] = [cfg.instruction or ""]
    leftover = torch.rand(1, policy.executable_steps - cfg.n_action_steps, cfg.action_feature.shape[0]) * 2 - 1
    times = {"plain": [], "rtc": []}
    torch.manual_seed(0)
    for i in range(warmup + n_chunks):
        for kind, kwargs in (("plain", {}), ("rtc", {"inference_delay": 2, "prev_chunk_left_over": leftover})):
            t0 = time.perf_counter()
            policy.predict_action_chunk(batch, **kwargs)
            if i >= warmup:
                times[kind].append(1000 * (time.perf_counter() - t0))
    plain, rtc = statistics.median(times["plain"]), statistics.median(times["rtc"])
    return {
        "chunks": n_chunks,
        "plain_ms_median": plain,
        "rtc_ms_median": rtc,
        "rtc_extra_pct": 100 * (rtc / plain - 1),
    }


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        description=__doc__.split("\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--checkpoint", type=Path, required=True, help="a TC-FMP pretrained_model folder (state PushT)")
    p.add_argument("--name", required=True, help="result file stem (say which run)")
    p.add_argument(
        "--group",
        default=None,
        help="subfolder of <out>/inference_delay/ (e.g. action_prefix: a recipe other than the main job's)",
    )
    p.add_argument("--delays", type=int, nargs="+", default=list(DEFAULT_DELAYS))
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--start-seed", type=int, default=EVAL_START_SEED, help="first env seed (default: the test range)")
    p.add_argument("--batch-size", type=int, default=EVAL_BATCH_SIZE, help="envs stepped together")
    p.add_argument("--episode-length", type=int, default=PUSHT_EPISODE_LENGTH)
    p.add_argument("--latency-chunks", type=int, default=50, help="chunks timed at batch 1 (0: skip)")
    p.add_argument("--modes", nargs="+", default=list(MODES), choices=MODES, help="execution modes to run")
    p.add_argument(
        "--n-action-steps",
        type=int,
        default=None,
        help="H_a: plan every H_a steps in every mode (default: the checkpoint's; inference only)",
    )
    p.add_argument("--rtc-schedule", default="LINEAR", choices=SCHEDULES, help="RTC's prefix weights")
    p.add_argument("--rtc-max-guidance-weight", type=float, default=10.0, help="RTC's cap of the guidance weight")
    p.add_argument(
        "--rtc-inpainting",
        default="guidance",
        choices=INPAINTING_METHODS,
        help="how RTC steers towards the leftover: LeRobot's guidance, or replacement by the straight path",
    )
    p.add_argument("--out", type=Path, default=REPO_ROOT / "benchmarks/results")
    return p


def main(argv: list[str] | None = None) -> int:
    # force: importing LeRobot has already configured the root logger (at WARNING).
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s", force=True)
    args = build_parser().parse_args(argv)
    if not (args.checkpoint / "config.json").is_file():
        raise SystemExit(f"{args.checkpoint} holds no config.json: pass a checkpoint's pretrained_model folder")
    policy_cfg = json.loads((args.checkpoint / "config.json").read_text())
    if policy_cfg.get("type") != "tcfmp":
        raise SystemExit(f"{args.checkpoint} is a `{policy_cfg.get('type')}` checkpoint; this benchmark runs TC-FMP")
    path = args.out / "inference_delay" / (args.group or "") / f"{args.name}.json"
    partial = path.with_name(f"{args.name}.partial.json")
    found = partial if partial.is_file() else path
    result = json.loads(found.read_text()) if found.is_file() else None
    budget = {"episodes": args.episodes, "start_seed": args.start_seed, "episode_length": args.episode_length}
    rtc = {"prefix_attention_schedule": args.rtc_schedule, "max_guidance_weight": args.rtc_max_guidance_weight}
    if args.rtc_inpainting != "guidance":  # files made before the option keep their settings key
        rtc["inpainting"] = args.rtc_inpainting
    if args.n_action_steps is not None:  # files made before the option keep their budget key
        budget["n_action_steps"] = args.n_action_steps
    settings = (budget, str(args.checkpoint), {**rtc, "execution_horizon": "leftover"})
    command = ["python", "benchmarks/inference_delay.py", *(argv if argv is not None else sys.argv[1:])]
    if result is None or (result.get("budget"), result.get("checkpoint"), result.get("rtc")) != settings:
        result = {
            "benchmark": "inference_delay",
            "command": command,
            "checkpoint": str(args.checkpoint),
            "budget": budget,
            "policy_config": policy_cfg,
            "rtc": {**rtc, "execution_horizon": "leftover"},
            # how `rtc` cells plan: guided inpainting, or conditioning for a policy trained with an action prefix
            "rtc_method": "action_prefix" if policy_cfg.get("rtc_prefix_max_delay") else "guided",
            "cells": [],
            "created_utc": datetime.now(UTC).isoformat(timespec="seconds"),
        }
    done = {(c["delay"], c["mode"]) for c in result["cells"]}
    env_cfg = make_pusht_env_config("state", args.episode_length)
    for delay, mode in cells(args.delays):
        if mode not in args.modes:
            continue
        if (delay, mode) in done:
            logger.info("d = %d, %s: done, skipped", delay, mode)
            continue
        numbers = evaluate_in_env(
            args.checkpoint,
            env_cfg,
            n_episodes=args.episodes,
            batch_size=args.batch_size,
            start_seed=args.start_seed,
            prepare_policy=lambda policy, d=delay, m=mode: DelayedChunks(
                policy, d, m, rtc, args.n_action_steps
            ).attach(),
        )
        cell = {"delay": delay, "mode": mode, **{k: numbers[k] for k in ("pc_success", "avg_max_reward", "eval_ep_s")}}
        cell.update({k: numbers[k] for k in ("successes", "max_rewards", "seeds")})
        result["cells"].append(cell)
        if command != result["command"]:  # a later command added cells to the file: say which, and when
            added = result.setdefault("extended_by", [])
            if not added or added[-1]["command"] != command:
                now = datetime.now(UTC).isoformat(timespec="seconds")
                added.append({"command": command, "created_utc": now, "git": git_info(), "cells": []})
            added[-1]["cells"].append([delay, mode])
        result.update(machine=machine_info("cpu"), git=git_info())
        write_json_atomic(partial, result)
        logger.info(
            "d = %d, %s: %.1f %% success, avg max reward %.3f", delay, mode, cell["pc_success"], cell["avg_max_reward"]
        )
    if args.latency_chunks > 0 and "latency" not in result:
        result["latency"] = chunk_latency(args.checkpoint, args.latency_chunks, inpainting=args.rtc_inpainting)
        result.update(machine=machine_info("cpu"), git=git_info())
        logger.info("chunk latency: %s", result["latency"])
    logger.info("-> %s", finish_partial(path, partial, result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
