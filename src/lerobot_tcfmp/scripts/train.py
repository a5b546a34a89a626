"""`tcfmp-train`: lerobot-train's configuration and checkpoints, with the dataset held in memory.

Takes exactly lerobot-train's flags (`--policy.type=tcfmp --dataset.repo_id=... --dataset.root=...
--config_path=...`) and builds the dataset, policy, processors, optimiser and scheduler with LeRobot's
own factories; it writes LeRobot checkpoints (`checkpoints/<step>/pretrained_model`, `last`) that
lerobot-eval and `from_pretrained` read. Only the data path differs: windows are cut from
tensors in memory (`InMemoryWindows`) instead of per-sample Arrow queries, which on a 2-core CPU is
what makes state-based PushT training fit in minutes. Single process, single device; for GPUs,
multi-GPU or video datasets use lerobot-train.

Held-out loss as lerobot-train computes it: `--dataset.eval_split=0.1 --eval_steps=N` holds out the
last 10 % of the episodes (LeRobot's `make_train_eval_datasets`) and every N steps logs the flow-matching
loss on them and, with the same noise and times, on as many training windows (`--max_eval_samples`
caps both); the curve is written to `<output_dir>/loss_curve.json`. Training stops with an error at
the first non-finite loss or gradient, naming the step and the batch's source frames; no checkpoint is
written after it. With `--policy.path` (fine-tuning) the checkpoint's processor files are checked first
(`lerobot_tcfmp.processor_safety`): a step class outside LeRobot's registry is refused, not run.

Resuming, as lerobot-train does: `tcfmp-train --config_path=<run>/checkpoints/last/pretrained_model/train_config.json
--resume=true` (any flag may still override, e.g. a larger `--steps`) continues the run in its own output folder
from that checkpoint: its weights (EMA included) and processors, the optimiser, scheduler and RNG states LeRobot
saved in `training_state/`, and the data order (the window sampler is replayed to the checkpoint's step). A run
stopped after a checkpoint and resumed ends with the same weights as one that never stopped
(`tests/cli/test_lerobot_cli.py`); without `--output_dir` it writes into the checkpoint's own run folder.
"""

import json
import logging
import sys
import time
from pathlib import Path

import torch

from lerobot.common.train_utils import (
    get_step_checkpoint_dir,
    should_save_checkpoint,
    update_last_checkpoint,
)
from lerobot.configs import parser
from lerobot.configs.train import TrainPipelineConfig
from lerobot.datasets.factory import make_train_eval_datasets
from lerobot.optim.factory import make_optimizer_and_scheduler
from lerobot.optim.optimizers import load_optimizer_state
from lerobot.optim.schedulers import load_scheduler_state
from lerobot.policies import make_policy, make_pre_post_processors
from lerobot.utils.constants import PRETRAINED_MODEL_DIR, TRAINING_STATE_DIR
from lerobot.utils.random_utils import load_rng_state, set_seed
from lerobot.utils.utils import init_logging

from lerobot_tcfmp.compat import config_path_args, save_checkpoint
from lerobot_tcfmp.data.in_memory_windows import InMemoryWindows
from lerobot_tcfmp.files import write_json_atomic
from lerobot_tcfmp.processor_safety import check_processor_files


def train(cfg: TrainPipelineConfig) -> Path:
    """Train and return the last checkpoint's `pretrained_model` directory."""
    if cfg.resume:
        check_resume_arguments()
    cfg.validate()
    resume_dir = resume_checkpoint(cfg) if cfg.resume else None
    started_from = cfg.policy.pretrained_path  # what the run started from (the teacher of a student), kept
    if resume_dir is not None:
        if parser.parse_arg("output_dir") is None:  # the checkpoint's own run, wherever it now lies
            cfg.output_dir = resume_dir.resolve().parent.parent
        cfg.policy.pretrained_path = resume_dir.resolve() / PRETRAINED_MODEL_DIR  # its weights and processors
    if cfg.seed is not None:
        set_seed(cfg.seed)
    torch.device(cfg.policy.device or "cpu")  # an unknown --policy.device fails here, before any data is read

    # LeRobot's loader with the policy's delta timestamps; eval_dataset holds out episodes (eval_split)
    dataset, eval_dataset = make_train_eval_datasets(cfg)
    if cfg.policy.pretrained_path:  # fine-tuning: never build processors that run code from a checkpoint
        check_processor_files(cfg.policy.pretrained_path)
    policy = make_policy(cfg=cfg.policy, ds_meta=dataset.meta, rename_map=cfg.rename_map)
    preprocessor, postprocessor = make_pre_post_processors(
        policy_cfg=cfg.policy, pretrained_path=cfg.policy.pretrained_path, dataset_stats=dataset.meta.stats
    )
    cfg.policy.pretrained_path = started_from
    optimizer, scheduler = make_optimizer_and_scheduler(cfg, policy)
    windows = InMemoryWindows(
        dataset, drop_n_last_frames=getattr(cfg.policy, "drop_n_last_frames", 0), seed=cfg.seed or 0
    )
    start_step = 0
    if resume_dir is not None:
        state_dir = resume_dir / TRAINING_STATE_DIR
        saved = json.loads((state_dir / "training_step.json").read_text())
        start_step = int(saved["step"])
        if start_step >= cfg.steps:
            raise ValueError(
                f"{resume_dir} is at step {start_step} and the run has --steps={cfg.steps}: nothing to resume. Pass "
                "a larger --steps to train further."
            )
        optimizer = load_optimizer_state(optimizer, state_dir)
        if scheduler is not None:
            scheduler = load_scheduler_state(scheduler, state_dir)
        saved_batch = int(saved.get("batch_size", cfg.batch_size))
        if saved_batch != cfg.batch_size:
            logging.warning(
                "Resuming at --batch_size=%d after %d steps at batch %d: the data order continues from the same "
                "point, but the run is no longer the one that never stopped.",
                cfg.batch_size,
                start_step,
                saved_batch,
            )
        windows.skip(start_step, saved_batch)  # the batches drawn before the checkpoint, at their batch size
        logging.info("tcfmp-train: resuming %s after step %d of %d", resume_dir, start_step, cfg.steps)
    loss_curve = None
    if eval_dataset is not None and cfg.eval_steps > 0:
        eval_windows = InMemoryWindows(eval_dataset, drop_n_last_frames=getattr(cfg.policy, "drop_n_last_frames", 0))
        eval_starts = eval_windows.evenly_spaced_starts(cfg.max_eval_samples)
        train_starts = windows.evenly_spaced_starts(len(eval_starts))
        loss_curve = {
            "train_episodes": dataset.num_episodes,
            "eval_episodes": eval_dataset.num_episodes,
            "windows_each": len(eval_starts),
            "points": [],
        }
        curve_path = Path(cfg.output_dir) / "loss_curve.json"
        if resume_dir is not None and curve_path.is_file():  # the stopped run's points up to the checkpoint
            old = json.loads(curve_path.read_text()).get("points", [])
            loss_curve["points"] = [p for p in old if p["step"] <= start_step]
    n_params = sum(p.numel() for p in policy.parameters() if p.requires_grad)
    logging.info(
        "tcfmp-train: %s, %d learnable parameters, %d frames, %d episodes, %d steps at batch %d -> %s",
        cfg.policy.type,
        n_params,
        dataset.num_frames,
        dataset.num_episodes,
        cfg.steps,
        cfg.batch_size,
        cfg.output_dir,
    )

    policy.train()
    if resume_dir is not None:  # last, after everything that draws random numbers while it is built
        if hasattr(policy, "load_for_resume"):
            policy.load_for_resume()
        load_rng_state(resume_dir / TRAINING_STATE_DIR)
    last_dir = None
    t_start = t_log = time.perf_counter()
    loss_sum, n_log = 0.0, 0
    for step in range(start_step + 1, cfg.steps + 1):
        raw, indices = windows.sample(cfg.batch_size, return_indices=True)
        batch = preprocessor(raw)
        loss, _ = policy.forward(batch)
        if not torch.isfinite(loss):
            raise FloatingPointError(_non_finite_message("loss", loss.item(), step, windows, indices, raw))
        loss.backward()
        grad_norm = torch.nn.utils.clip_grad_norm_(  # foreach: 74.4 -> 72.8 ms/step (train_step_speed.py)
            policy.parameters(),
            cfg.optimizer.grad_clip_norm if cfg.optimizer.grad_clip_norm > 0 else float("inf"),
            foreach=True,
        )
        if not torch.isfinite(grad_norm):
            raise FloatingPointError(
                _non_finite_message("gradient norm", grad_norm.item(), step, windows, indices, raw)
            )
        optimizer.step()
        optimizer.zero_grad()
        if scheduler is not None:
            scheduler.step()
        if hasattr(policy, "update"):
            policy.update()
        loss_sum, n_log = loss_sum + loss.item(), n_log + 1

        if cfg.log_freq > 0 and step % cfg.log_freq == 0:
            now = time.perf_counter()
            eta_min = (now - t_start) / (step - start_step) * (cfg.steps - step) / 60
            logging.info(
                "step %d/%d loss %.4f grad_norm %.3f lr %.2e %.1f samples/s, ETA %.1f min",
                step,
                cfg.steps,
                loss_sum / n_log,
                grad_norm.item(),
                optimizer.param_groups[0]["lr"],
                n_log * cfg.batch_size / (now - t_log),
                eta_min,
            )
            t_log, loss_sum, n_log = now, 0.0, 0
        if loss_curve is not None and (step % cfg.eval_steps == 0 or step == cfg.steps):
            point = {
                "step": step,
                "train_loss": heldout_flow_loss(policy, preprocessor, windows, train_starts, cfg.batch_size),
                "eval_loss": heldout_flow_loss(policy, preprocessor, eval_windows, eval_starts, cfg.batch_size),
            }
            loss_curve["points"].append(point)
            write_json_atomic(Path(cfg.output_dir) / "loss_curve.json", loss_curve)
            logging.info(
                "step %d: train_loss=%.4f eval_loss=%.4f (%d held-out episodes)",
                step,
                point["train_loss"],
                point["eval_loss"],
                eval_dataset.num_episodes,
            )
        if cfg.save_checkpoint and should_save_checkpoint(step, cfg.save_freq, cfg.steps):
            checkpoint_dir = get_step_checkpoint_dir(cfg.output_dir, cfg.steps, step)
            save_checkpoint(
                checkpoint_dir=checkpoint_dir,
                step=step,
                cfg=cfg,
                policy=policy,
                optimizer=optimizer,
                scheduler=scheduler,
                preprocessor=preprocessor,
                postprocessor=postprocessor,
            )
            update_last_checkpoint(checkpoint_dir)
            last_dir = checkpoint_dir / "pretrained_model"
            logging.info("Checkpoint after step %d: %s", step, checkpoint_dir)
    return last_dir


def check_resume_arguments() -> None:
    """Refuse `--resume=true` without a local checkpoint config, or with `--policy.path`, before LeRobot's own
    parsing would take a missing path for a Hub repo id."""
    config_path = parser.parse_arg("config_path")
    if parser.get_path_arg("policy"):
        raise ValueError(
            "--resume=true continues a run from its checkpoint's config; --policy.path starts a new one from "
            "weights (fine-tuning). Pass one of them."
        )
    if not config_path or not Path(config_path).exists():
        raise ValueError(
            "--resume=true needs --config_path=<run>/checkpoints/<step or last>/pretrained_model/train_config.json, "
            f"a local file (got {config_path!r}; tcfmp-train resumes no Hub runs)."
        )


def resume_checkpoint(cfg: TrainPipelineConfig) -> Path:
    """The checkpoint step folder `--resume=true` continues from (LeRobot's `cfg.checkpoint_path`), checked."""
    checkpoint = getattr(cfg, "checkpoint_path", None)
    if checkpoint is None or not (Path(checkpoint) / PRETRAINED_MODEL_DIR).is_dir():
        raise ValueError(
            "--resume=true needs --config_path=<run>/checkpoints/<step or last>/pretrained_model/train_config.json "
            f"naming a local checkpoint (got checkpoint {checkpoint})."
        )
    checkpoint = Path(checkpoint)
    state_file = checkpoint / TRAINING_STATE_DIR / "training_step.json"
    if not state_file.is_file():
        raise ValueError(
            f"{checkpoint} has no {TRAINING_STATE_DIR}/training_step.json: it holds a model but no training state "
            "(optimizer, scheduler, RNG), so it cannot be resumed. Fine-tune from it instead with --policy.path="
            f"{checkpoint / PRETRAINED_MODEL_DIR}."
        )
    return checkpoint


def heldout_flow_loss(
    policy, preprocessor, windows: InMemoryWindows, starts: torch.Tensor, batch_size: int, seed: int = 0
) -> float:
    """Mean per-window training loss over `starts`, with fixed noise and times (`seed`), in eval mode.

    The same seed for training and held-out windows makes the two numbers the same estimator. The
    global RNG state is restored afterwards, so training continues exactly as without the evaluation.
    """
    was_training = policy.training
    policy.eval()
    total, count = 0.0, 0
    devices = [torch.cuda.current_device()] if torch.cuda.is_available() else []  # manual_seed seeds CUDA too
    with torch.no_grad(), torch.random.fork_rng(devices=devices):
        torch.manual_seed(seed)
        for i in range(0, len(starts), batch_size):
            batch = preprocessor(windows.batch(starts[i : i + batch_size]))
            losses, _ = policy.forward(batch, reduction="none")
            total, count = total + float(losses.sum()), count + len(losses)
    policy.train(was_training)
    return total / max(count, 1)


def _non_finite_message(what: str, value: float, step: int, windows: InMemoryWindows, indices, raw: dict) -> str:
    bad = []
    for key, tensor in raw.items():
        if isinstance(tensor, torch.Tensor) and tensor.is_floating_point():
            rows = (~torch.isfinite(tensor)).reshape(len(tensor), -1).any(dim=1)
            bad += [f"{key} at {src}" for src, r in zip(windows.describe(indices), rows.tolist(), strict=True) if r]
    where = (
        ("non-finite input values: " + "; ".join(bad[:5]) + (" ..." if len(bad) > 5 else ""))
        if bad
        else (
            "the batch's inputs are all finite (windows: " + ", ".join(windows.describe(indices)[:3]) + " ...); "
            "lower --policy.optimizer_lr or check the normalisation stats"
        )
    )
    return (
        f"Non-finite {what} ({value}) at step {step}; stopped before the optimiser step, so no checkpoint "
        f"holds non-finite weights. {where}."
    )


@parser.wrap()
def _main(cfg: TrainPipelineConfig):
    return train(cfg)


def main():
    init_logging()
    from lerobot.utils.import_utils import register_third_party_plugins

    register_third_party_plugins()  # as lerobot-train: other installed policy/env plugins become usable
    sys.argv = config_path_args(sys.argv)  # configs/ use 0.7's `trackio` section: renamed for 0.6.1
    _main()


if __name__ == "__main__":
    main()
