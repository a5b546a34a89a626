"""`tcfmp-train`: lerobot-train's configuration and checkpoints, with the dataset held in memory.

Takes exactly lerobot-train's flags (`--policy.type=tcfmp --dataset.repo_id=... --dataset.root=...
--config_path=...`) and builds the dataset, policy, processors, optimiser and scheduler with LeRobot's
own factories; it writes LeRobot checkpoints (`checkpoints/<step>/pretrained_model`, `last`) that
lerobot-eval, `from_pretrained` and `--resume` read. Only the data path differs: windows are cut from
tensors in memory (`InMemoryWindows`) instead of per-sample Arrow queries, which on a 2-core CPU is
what makes state-based PushT training fit in minutes. Single process, single device; for GPUs,
multi-GPU or video datasets use lerobot-train.
"""

import logging
import time
from pathlib import Path

import torch

from lerobot.common.train_utils import (
    get_step_checkpoint_dir,
    save_checkpoint,
    should_save_checkpoint,
    update_last_checkpoint,
)
from lerobot.configs import parser
from lerobot.configs.train import TrainPipelineConfig
from lerobot.datasets.factory import make_dataset
from lerobot.optim.factory import make_optimizer_and_scheduler
from lerobot.policies import make_policy, make_pre_post_processors
from lerobot.utils.random_utils import set_seed
from lerobot.utils.utils import init_logging

from lerobot_tcfmp.data.in_memory_windows import InMemoryWindows


def train(cfg: TrainPipelineConfig) -> Path:
    """Train and return the last checkpoint's `pretrained_model` directory."""
    cfg.validate()
    if cfg.resume:
        raise ValueError("tcfmp-train does not resume runs: use lerobot-train --resume=true on its checkpoints.")
    if cfg.seed is not None:
        set_seed(cfg.seed)
    device = torch.device(cfg.policy.device or "cpu")

    dataset = make_dataset(cfg)  # LeRobot's loader, with the policy's delta timestamps
    policy = make_policy(cfg=cfg.policy, ds_meta=dataset.meta, rename_map=cfg.rename_map)
    preprocessor, postprocessor = make_pre_post_processors(
        policy_cfg=cfg.policy, pretrained_path=cfg.policy.pretrained_path, dataset_stats=dataset.meta.stats
    )
    optimizer, scheduler = make_optimizer_and_scheduler(cfg, policy)
    windows = InMemoryWindows(
        dataset, drop_n_last_frames=getattr(cfg.policy, "drop_n_last_frames", 0), seed=cfg.seed or 0
    )
    n_params = sum(p.numel() for p in policy.parameters() if p.requires_grad)
    logging.info(
        "tcfmp-train: %s, %d learnable parameters, %d frames, %d episodes, %d steps at batch %d -> %s",
        cfg.policy.type, n_params, dataset.num_frames, dataset.num_episodes, cfg.steps, cfg.batch_size,
        cfg.output_dir,
    )

    policy.train()
    last_dir = None
    t_start = t_log = time.perf_counter()
    loss_sum, n_log = 0.0, 0
    for step in range(1, cfg.steps + 1):
        batch = preprocessor(windows.sample(cfg.batch_size))
        loss, _ = policy.forward(batch)
        loss.backward()
        grad_norm = torch.nn.utils.clip_grad_norm_(
            policy.parameters(), cfg.optimizer.grad_clip_norm if cfg.optimizer.grad_clip_norm > 0 else float("inf")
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
            eta_min = (now - t_start) / step * (cfg.steps - step) / 60
            logging.info(
                "step %d/%d loss %.4f grad_norm %.3f lr %.2e %.1f samples/s, ETA %.1f min",
                step, cfg.steps, loss_sum / n_log, grad_norm.item(), optimizer.param_groups[0]["lr"],
                n_log * cfg.batch_size / (now - t_log), eta_min,
            )
            t_log, loss_sum, n_log = now, 0.0, 0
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
                num_processes=1,
                batch_size=cfg.batch_size,
            )
            update_last_checkpoint(checkpoint_dir)
            last_dir = checkpoint_dir / "pretrained_model"
            logging.info("Checkpoint after step %d: %s", step, checkpoint_dir)
    return last_dir


@parser.wrap()
def _main(cfg: TrainPipelineConfig):
    return train(cfg)


def main():
    init_logging()
    from lerobot.utils.import_utils import register_third_party_plugins

    register_third_party_plugins()  # as lerobot-train: other installed policy/env plugins become usable
    _main()


if __name__ == "__main__":
    main()
