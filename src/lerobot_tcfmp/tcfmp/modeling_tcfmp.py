"""TC-FMP: Text-Conditioned Flow Matching Policy (LeRobot policy).

Flow time runs from t = 0 (Gaussian noise) to t = 1 (the demonstrated action chunk); see
`lerobot_tcfmp.flow.paths`. Training (the paper's Algorithm 1): x_t = t z + (1 - t) eps with
t ~ U[0, 1], regress v(x_t, t, c) on z - eps, with the text replaced by a learned null embedding
with probability `cfg_drop_prob`. Inference (Algorithm 2): encode the H_o observations and the
instruction once per chunk, integrate the guided velocity from noise with Heun or Euler, execute
H_a of the H_p actions, re-plan. With Real-Time Chunking (`predict_action_chunk(..., inference_delay=d,
prev_chunk_left_over=Y)`, `lerobot_tcfmp.flow.inpainting`) the new chunk is also steered to agree with the
previous chunk's actions that run while it is computed.

Shape letters: B batch, S = H_o observation steps, N cameras, T = H_p chunk length, A action dim.
"""

import logging
from pathlib import Path

import torch
import torch.nn.functional as F  # noqa: N812
from torch import Tensor, nn
from torch.optim.swa_utils import AveragedModel, get_ema_multi_avg_fn

from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_STATE

from lerobot_tcfmp import compat
from lerobot_tcfmp.flow import action_prefix, guidance, inpainting, paths, solvers, time_grids, time_sampling
from lerobot_tcfmp.instructions import paraphrases
from lerobot_tcfmp.instructions.guard import InstructionGuard
from lerobot_tcfmp.instructions.task_map import TaskMap
from lerobot_tcfmp.nn.embeddings import TimeEmbedding
from lerobot_tcfmp.nn.observation import observation_encoder_from_config
from lerobot_tcfmp.nn.text import CachedTextEncoder, sentence_transformer_encode_fn
from lerobot_tcfmp.nn.unet1d import ConditionalUnet1D, VelocityNetwork
from lerobot_tcfmp.queues import queued_observations
from lerobot_tcfmp.receding_horizon.modeling import RecedingHorizonPolicy, check_action_chunk
from lerobot_tcfmp.tcfmp.configuration_tcfmp import TCFMPConfig

TASK = "task"
# The episode clock's key (seconds since the episode's reset): LeRobot datasets' per-frame `timestamp`.
EPISODE_TIME = "timestamp"
# The clock's sinusoid runs at up to 10 rad per second of episode time (periods from 0.6 s up).
CLOCK_SCALE = 10.0
# RTC settings when the caller sets none (`config.rtc_config`, LeRobot 0.7's `--inference.rtc.*`): LeRobot's
# `RTCConfig` defaults.
RTC_DEFAULTS = {"prefix_attention_schedule": "LINEAR", "max_guidance_weight": 10.0}


class TCFMPPolicy(RecedingHorizonPolicy):
    """LeRobot shell of TC-FMP: instruction handling and EMA on top of the receding-horizon shell
    (queues, `select_action`, loss reduction, checked loading: `lerobot_tcfmp.receding_horizon`)."""

    config_class = TCFMPConfig
    name = "tcfmp"
    loss_name = "fm_loss"
    # May be missing from a checkpoint (trained before the guard): fine-tuning or distilling it with a dataset
    # fills them from the text encoder at the first step (`known_embeddings`).
    fillable_buffers = ("known_instruction_embeddings",)

    def __init__(self, config: TCFMPConfig, dataset_meta=None, **kwargs):
        """`dataset_meta` (from `make_policy` when training starts) gives the training tasks, recorded in
        `config.known_instructions` with their phrasings; other `kwargs` (dataset_stats) are accepted and
        unused: normalisation lives in the processors."""
        self._paraphrase_sampler = None
        if config.use_text and dataset_meta is not None:
            tasks = [config.instruction] if config.instruction else [str(t) for t in dataset_meta.tasks.index]
            table = None
            if config.instruction_paraphrases:
                table = paraphrases.training_table(config.instruction_paraphrases, tasks, dataset_meta.root)
                self._paraphrase_sampler = paraphrases.ParaphraseSampler(table)
            if not config.known_instructions:
                config.known_instructions = paraphrases.known_instructions(tasks, table)
                config.known_instruction_tasks = paraphrases.task_rows(config.known_instructions, tasks, table)
        super().__init__(config)
        self.model = TCFMPModel(config)
        self.ema = (
            AveragedModel(self.model, multi_avg_fn=get_ema_multi_avg_fn(config.ema_decay), use_buffers=True)
            if config.use_ema
            else None
        )
        self.text_encoder = (
            CachedTextEncoder(lambda: sentence_transformer_encode_fn(config.text_encoder), config.text_embed_dim)
            if config.use_text
            else None
        )
        self._warned_no_text = False
        self._told_override = False
        self._warned_delay = False
        self._guard: InstructionGuard | None = None
        self._teacher: list[TCFMPModel] = []  # a list: the frozen teacher is no submodule (never saved)
        self._task_map: TaskMap | None = None
        if config.use_text and config.known_instructions:
            # filled by the text encoder at the first training step (`known_embeddings`), then saved
            self.register_buffer(
                "known_instruction_embeddings", torch.zeros(len(config.known_instructions), config.text_embed_dim)
            )

    # ---- LeRobot contract -------------------------------------------------------------------------
    def update(self) -> None:
        """Called by lerobot-train after every optimiser step: advance the EMA of the weights."""
        if self.ema is not None:
            self.ema.update_parameters(self.model)

    @property
    def inference_model(self) -> "TCFMPModel":
        return self.ema.module if self.ema is not None else self.model

    def compute_losses(self, batch: dict) -> Tensor:
        """Flow-matching loss per sample (B,); the batch also holds `task`, a list of B strings, unless
        `instruction` is set or `use_text` is False."""
        text_emb = has_text = None
        if self.config.use_text:
            texts = self._instructions(batch, batch[OBS_STATE].shape[0])
            if texts is None:
                raise ValueError(
                    "TC-FMP with use_text=true needs an instruction per sample, but the batch has no 'task'. "
                    'Use a dataset whose frames carry a task string, set `--policy.instruction="..."`, '
                    "or train FMP without text with `--policy.use_text=false`."
                )
            self.known_embeddings()
            texts = self._training_phrasings(texts)
            text_emb, has_text = self._encode_text(texts, device=batch[OBS_STATE].device)
            if text_emb is not None and self.config.text_embedding_noise > 0:
                noise = torch.randn_like(text_emb) * self.config.text_embedding_noise
                text_emb = F.normalize(text_emb + noise, dim=-1)
        if self.config.distill_teacher:
            return self.model.distillation_loss(batch, text_emb, has_text, self.teacher_model())
        return self.model.compute_loss(batch, text_emb, has_text)

    def load_for_resume(self) -> None:
        """Load now what a fresh run's first training step loads: the text encoder, filled with the known
        instructions as that step fills it (`known_embeddings`), and the distillation teacher. `tcfmp-train
        --resume=true` calls it before restoring the RNG state, so that loading (which initialises layers from
        the global RNG) draws nothing the run that never stopped did not draw at its first step."""
        device = next(self.model.parameters()).device
        if self.text_encoder is not None and self.config.known_instructions:
            self.text_encoder(self.config.known_instructions, device=device)
        if self.config.distill_teacher:
            self.teacher_model()

    def teacher_model(self) -> "TCFMPModel":
        """The frozen network of `config.distill_teacher`, loaded at the first training step with the sampler
        `distill_teacher_steps` / `distill_teacher_time_grid` (None: the teacher's own) and its guidance."""
        if not self._teacher:
            cfg = self.config
            overrides = {}
            if cfg.distill_teacher_steps is not None:
                overrides["num_inference_steps"] = cfg.distill_teacher_steps
            if cfg.distill_teacher_time_grid is not None:
                overrides.update(time_grids.time_grid_fields(cfg.distill_teacher_time_grid))
            path = Path(cfg.distill_teacher)
            if not (path / "config.json").is_file():
                raise FileNotFoundError(
                    f"distill_teacher={cfg.distill_teacher!r} is no TC-FMP checkpoint (no config.json there): pass "
                    "the teacher's `.../checkpoints/<step>/pretrained_model` folder, or, to train this distilled "
                    "student further as an ordinary policy, `--policy.distill_teacher=null`."
                )
            teacher_cfg = TCFMPConfig.from_pretrained(path)
            for key, value in overrides.items():
                setattr(teacher_cfg, key, value)
            teacher = TCFMPPolicy.from_pretrained(path, config=teacher_cfg)
            if teacher.config.text_encoder != cfg.text_encoder or teacher.config.use_text != cfg.use_text:
                raise ValueError(
                    f"The teacher reads instructions with {teacher.config.text_encoder!r} (use_text="
                    f"{teacher.config.use_text}), this student with {cfg.text_encoder!r} (use_text={cfg.use_text}): "
                    "a student must keep its teacher's text encoder."
                )
            model = teacher.inference_model.to(next(self.model.parameters()).device).eval()
            model.requires_grad_(False)
            self._teacher.append(model)
            tc = teacher.config
            grid = tc.time_grid + {"jump": f":{tc.time_grid_jump:g}", "front_loaded": f":{tc.time_grid_power:g}"}.get(
                tc.time_grid, ""
            )
            logging.info(
                "Distilling %s (%s-%d, w = %g, time grid %s) into %d unguided step(s).",
                path,
                tc.solver,
                tc.num_inference_steps,
                tc.guidance_scale,
                grid,
                cfg.num_inference_steps,
            )
        return self._teacher[0]

    @torch.no_grad()
    def predict_action_chunk(
        self,
        batch: dict,
        noise: Tensor | None = None,
        *,
        inference_delay: int | None = None,
        prev_chunk_left_over: Tensor | None = None,
        execution_horizon: int | None = None,
        **kwargs,
    ) -> Tensor:
        """The whole executable chunk, (B, H_p - H_o + 1, A) in the policy's (normalised) action space: from
        the current step on, of which `select_action` executes the first H_a. Observations: the H_o queued
        ones (online) or the batch's (offline, (B, S, ...); (B, ...) when H_o = 1, as LeRobot 0.7's chunk
        inference sends them). With the episode clock on, the time is batch["timestamp"] (B,) seconds; online
        without it, that of the newest queued observation (`select_action` steps since the reset).

        Real-Time Chunking (guided, `lerobot_tcfmp.flow.inpainting`): `prev_chunk_left_over` (L, A) or
        (B, L, A), the previous chunk's actions not yet executed when this one was requested (normalised, as
        this method returned them), aligned with this chunk's first action; `inference_delay` d, how many of
        them run before this chunk arrives (matched fully); `execution_horizon`, how far the blend reaches
        (default `config.rtc_config.execution_horizon` if set, else L). Settings `prefix_attention_schedule`
        and `max_guidance_weight` come from `config.rtc_config` (LeRobot's `RTCConfig`) when set. Without a
        leftover the sampler is exactly the one `select_action` uses."""
        fps = self.config.episode_clock_fps
        online = any(len(self._queues[k]) > 0 for k in self._queues if k != ACTION)
        if online:
            obs = queued_observations(self._queues)
        else:
            if batch[OBS_STATE].ndim == 2:  # one step, (B, Ds): LeRobot 0.7's chunk inference sends these
                if self.config.n_obs_steps != 1:
                    raise ValueError(
                        f"A batch of one observation step (`{OBS_STATE}` {tuple(batch[OBS_STATE].shape)}) plans only "
                        f"with n_obs_steps=1; this policy needs {self.config.n_obs_steps} steps, (B, S, ...)."
                    )
                batch = {**batch, **{k: batch[k].unsqueeze(1) for k in (OBS_STATE, OBS_ENV_STATE) if k in batch}}
            obs = self._stack_images(batch, add_time_dim=True)
        episode_time = None
        if fps is not None:
            if EPISODE_TIME in batch:
                episode_time = batch[EPISODE_TIME]
            elif online:  # the newest queued observation is that of the last `select_action` call
                episode_time = torch.full((obs[OBS_STATE].shape[0],), (self._episode_step - 1) / fps)
            else:
                raise ValueError(
                    f"TC-FMP with episode_clock_fps={fps} plans a chunk from a batch "
                    f"only with its time since the episode's reset: add batch['{EPISODE_TIME}'] (B,) in seconds, "
                    "or call select_action step by step after reset(), which counts the steps."
                )
        state, inpaint, prefix = obs[OBS_STATE], None, None
        if self.config.rtc_prefix_max_delay and prev_chunk_left_over is not None:
            prefix = self.rtc_action_prefix(prev_chunk_left_over, inference_delay, state)
        else:
            inpaint = self.rtc_inpainting(prev_chunk_left_over, inference_delay, execution_horizon, state)
        return self._sample(batch, obs, noise, episode_time=episode_time, inpaint=inpaint, prefix=prefix)

    def supports_rtc(self) -> bool:
        """Guided Real-Time Chunking: `predict_action_chunk` takes `inference_delay` and `prev_chunk_left_over`."""
        return True

    @property
    def executable_steps(self) -> int:
        """H_p - H_o + 1: the actions of a chunk from the current step on (the first H_o - 1 are in the past)."""
        return self.config.horizon - self.config.n_obs_steps + 1

    def chunk_inference_spec(self):
        """How LeRobot 0.7's asynchronous inference (`lerobot-rollout --inference.type=rtc|remote`,
        `lerobot-policy-server`) serves TC-FMP: whole chunks of `executable_steps` actions from the current
        observation, H_a of them played per chunk, guided RTC. Refused, with the fix, where the policy needs
        more than the current observation: that inference gives a policy nothing else."""
        cfg = self.config
        if cfg.n_obs_steps != 1:
            raise ValueError(
                f"TC-FMP with n_obs_steps={cfg.n_obs_steps} plans from its last {cfg.n_obs_steps} observations, but "
                "LeRobot's asynchronous inference gives a policy the current observation only. Run it with "
                "--inference.type=sync (select_action keeps the history), or train with --policy.n_obs_steps=1."
            )
        if cfg.episode_clock_fps is not None:
            raise ValueError(
                f"TC-FMP with episode_clock_fps={cfg.episode_clock_fps} conditions on the time since the episode's "
                "reset, which LeRobot's asynchronous inference does not send. Run it with --inference.type=sync."
            )
        return compat.chunk_policy_spec(self.executable_steps, cfg.n_action_steps, rtc=True)

    def rtc_inpainting(
        self,
        prev_chunk_left_over: Tensor | None,
        inference_delay: int | None,
        execution_horizon: int | None,
        state: Tensor,
    ) -> tuple[Tensor, Tensor, float] | None:
        """Guided RTC's (target (B, T, A), weights (T,), max guidance weight) for `TCFMPModel.sample_chunk`,
        the leftover placed at the chunk's current step (index H_o - 1); None without a leftover."""
        if prev_chunk_left_over is None:
            if inference_delay:
                raise ValueError(
                    f"inference_delay={inference_delay} needs prev_chunk_left_over, the previous chunk's actions "
                    "that run meanwhile; without a previous chunk pass neither."
                )
            return None
        settings = getattr(self.config, "rtc_config", None)
        schedule = getattr(settings, "prefix_attention_schedule", RTC_DEFAULTS["prefix_attention_schedule"])
        beta = float(getattr(settings, "max_guidance_weight", RTC_DEFAULTS["max_guidance_weight"]))
        left = self._leftover(prev_chunk_left_over, state)
        span, offset, length = self.executable_steps, self.config.n_obs_steps - 1, left.shape[1]
        horizon = execution_horizon or getattr(settings, "execution_horizon", None) or length
        delay = int(inference_delay or 0)
        target = state.new_zeros(state.shape[0], self.config.horizon, left.shape[2])
        target[:, offset : offset + length] = left
        weights = state.new_zeros(self.config.horizon)
        schedule = getattr(schedule, "value", schedule)  # LeRobot's RTCAttentionSchedule, or its name
        weights[offset:] = inpainting.prefix_weights(delay, min(horizon, length), span, schedule)
        return target, weights, beta

    def rtc_action_prefix(self, prev_chunk_left_over: Tensor, inference_delay: int | None, state: Tensor) -> Tensor:
        """RTC by action conditioning, for a policy trained with `rtc_prefix_max_delay`: the leftover's first d
        actions (d = `inference_delay` up to the trained maximum) as the network's prefix input (B, T, A + 1),
        placed at the chunk's current step (`flow.action_prefix`)."""
        trained, delay = self.config.rtc_prefix_max_delay, int(inference_delay or 0)
        if delay > trained and not self._warned_delay:
            logging.warning(
                "inference_delay=%d is more than this policy was trained to take (rtc_prefix_max_delay=%d): the "
                "new chunk is conditioned on the first %d leftover actions only. Train with a larger "
                "--policy.rtc_prefix_max_delay, or run inference faster.",
                delay,
                trained,
                trained,
            )
            self._warned_delay = True
        left = self._leftover(prev_chunk_left_over, state)
        offset, length = self.config.n_obs_steps - 1, left.shape[1]
        values = state.new_zeros(state.shape[0], self.config.horizon, left.shape[2])
        values[:, offset : offset + length] = left
        delays = torch.full((state.shape[0],), min(delay, trained, length), device=state.device)
        return action_prefix.prefix_input(values, action_prefix.known_positions(delays, self.config.horizon, offset))

    def _leftover(self, prev_chunk_left_over: Tensor, state: Tensor) -> Tensor:
        """The leftover as (B, L, A), L cut to the executable steps; ValueError naming the shapes otherwise."""
        batch_size, action_dim = state.shape[0], self.config.action_feature.shape[0]
        left = prev_chunk_left_over.to(state)
        left = left.unsqueeze(0) if left.ndim == 2 else left
        if left.ndim != 3 or left.shape[0] not in (1, batch_size) or left.shape[2] != action_dim:
            raise ValueError(
                f"prev_chunk_left_over must be (L, A={action_dim}) or (B={batch_size}, L, A), got "
                f"{tuple(prev_chunk_left_over.shape)}."
            )
        return left[:, : self.executable_steps].expand(batch_size, -1, -1)

    def plan_chunk(
        self,
        batch: dict,
        obs: dict[str, Tensor],
        noise: Tensor | None = None,
        episode_time: Tensor | None = None,
        **kwargs,
    ) -> Tensor:
        """The next H_a actions (B, H_a, A) from observations (B, S, ...) and the instruction of `batch`
        (`batch["task"]`, list of B strings, optional): once per chunk in `select_action`
        (`RecedingHorizonPolicy`), whose `noise=` (B, T, A) arrives here. With the episode clock on,
        `episode_time` (B,) seconds since the reset; None: the steps counted since `reset()`."""
        return self._sample(batch, obs, noise, episode_time=episode_time)[:, : self.config.n_action_steps]

    def _sample(
        self,
        batch: dict,
        obs: dict[str, Tensor],
        noise: Tensor | None = None,
        episode_time: Tensor | None = None,
        inpaint: tuple[Tensor, Tensor, float] | None = None,
        prefix: Tensor | None = None,
    ) -> Tensor:
        """The executable chunk (B, H_p - H_o + 1, A) (`plan_chunk`'s arguments; RTC's `inpaint` from
        `rtc_inpainting`, or `prefix` from `rtc_action_prefix`); the one place the instruction (`batch["task"]`)
        is read."""
        fps = self.config.episode_clock_fps
        if fps is not None:  # encode_observations converts and checks it
            if episode_time is None:
                episode_time = torch.full((obs[OBS_STATE].shape[0],), self._episode_step / fps)
            obs = {**obs, EPISODE_TIME: torch.as_tensor(episode_time)}
        text_emb = has_text = None
        if self.config.use_text:
            texts = self._instructions(batch, batch[OBS_STATE].shape[0])
            text_emb, has_text = self._encode_text(texts, device=obs[OBS_STATE].device)
            if text_emb is not None:
                self.instruction_guard().check(texts, text_emb)
                if self.config.instruction_mapping == "task":
                    text_emb = self.task_embeddings(text_emb)
            if text_emb is None and not self._warned_no_text:
                logging.warning(
                    "TC-FMP got no instruction (batch['task'] missing or empty and no `instruction` in the "
                    "config): sampling with the null text condition, without guidance. Pass "
                    '`--policy.instruction="..."` to condition on text.'
                )
                self._warned_no_text = True
        return self.inference_model.generate_actions(
            obs, text_emb, noise=noise, has_text=has_text, inpaint=inpaint, prefix=prefix
        )

    # ---- instructions -----------------------------------------------------------------------------
    def known_embeddings(self) -> Tensor | None:
        """(N, D) embeddings of `config.known_instructions` as stored in the checkpoint; computed by the text
        encoder when not yet filled (a policy built for training). None when the config records none."""
        known = getattr(self, "known_instruction_embeddings", None)
        if known is None:
            return None
        if (known.norm(dim=-1) == 0).any():
            known.copy_(self.text_encoder(self.config.known_instructions, device=known.device))
        return known

    def instruction_guard(self) -> InstructionGuard:
        """The guard of `config.instruction_guard`, built at the first instruction; with the stored embeddings
        it also checks once that the text encoder still gives them (another encoder makes every
        instruction unknown to the network)."""
        if self._guard is None:
            cfg = self.config
            known = self.known_embeddings()
            mode = cfg.instruction_guard
            if known is None:
                if mode != "off":
                    logging.info("This checkpoint records no known instructions (trained before the guard): no check.")
                mode, known = "off", torch.zeros(0, cfg.text_embed_dim)
            elif mode != "off":
                now = self.text_encoder(cfg.known_instructions, device=known.device)
                agreement = F.cosine_similarity(now, known, dim=-1).min().item()
                if agreement < 0.99:
                    logging.warning(
                        "The text encoder %r embeds this policy's training instructions differently from training "
                        "(lowest cosine similarity %.3f): it is not the encoder the policy was trained with; check "
                        "--policy.text_encoder.",
                        cfg.text_encoder,
                        agreement,
                    )
            names = cfg.known_instructions if len(known) else []
            self._guard = InstructionGuard(names, known, cfg.instruction_guard_threshold, mode)
        return self._guard

    def task_embeddings(self, text_emb: Tensor) -> Tensor:
        """`instruction_mapping="task"`: each instruction's embedding (B, D) replaced by that of the training task
        sentence it most likely names (`lerobot_tcfmp.instructions.task_map`)."""
        known = self.known_embeddings()
        if known is None:
            raise ValueError(
                "instruction_mapping='task' needs the instructions the policy was trained on, which this checkpoint "
                "does not record (trained before they were saved): use --policy.instruction_mapping=embedding."
            )
        if self._task_map is None:
            self._task_map = TaskMap(known, self._known_task_rows())
        return known[self._task_map(text_emb).to(known.device)].to(text_emb)

    def _known_task_rows(self) -> list[int]:
        """`config.known_instruction_tasks`, or for checkpoints saved without it, the task of each known
        instruction found in the paraphrase table it was trained with (each its own task without one)."""
        cfg = self.config
        if cfg.known_instruction_tasks:
            return list(cfg.known_instruction_tasks)
        table = None
        path = cfg.instruction_paraphrases
        if path:  # without its table every phrasing would count as its own task: refuse, never degrade silently
            if path == paraphrases.FROM_DATASET or not Path(path).is_file():
                raise ValueError(
                    f"instruction_mapping='task' on a checkpoint saved before it recorded the task of each known "
                    f"instruction needs the paraphrase table it was trained with, instruction_paraphrases={path!r}, "
                    "which is not a file here. Pass it: --policy.instruction_paraphrases=<the table> (e.g. "
                    "configs/instructions/two_goal.json), or use --policy.instruction_mapping=embedding."
                )
            table = paraphrases.load_paraphrase_table(path)
        tasks = [t for t in cfg.known_instructions if table and t in table]
        return paraphrases.task_rows(cfg.known_instructions, tasks, table)

    def _training_phrasings(self, texts: list[str]) -> list[str]:
        """Each window's instruction replaced by a phrasing of its task drawn from the paraphrase table."""
        if not self.config.instruction_paraphrases:
            return texts
        if self._paraphrase_sampler is None:  # resumed or fine-tuned: the table is read when training starts
            path = paraphrases.resolve_table_path(self.config.instruction_paraphrases, None)
            self._paraphrase_sampler = paraphrases.ParaphraseSampler(paraphrases.load_paraphrase_table(path))
        return self._paraphrase_sampler(texts)

    # ---- helpers ----------------------------------------------------------------------------------
    def _encode_text(self, texts: list[str] | None, device: torch.device) -> tuple[Tensor | None, Tensor | None]:
        """Frozen sentence embeddings (B, D) of the instructions and which of them are non-empty (B,) bool;
        (None, None) when there is no text at all. The model swaps in its null embedding (`text_condition`)."""
        if texts is None or not any(texts):
            return None, None
        return self.text_encoder(texts, device=device), torch.tensor([bool(t) for t in texts], device=device)

    def _instructions(self, batch: dict, batch_size: int) -> list[str] | None:
        """The instruction strings of a batch: `config.instruction` if set, else batch['task'], else None."""
        texts = batch.get(TASK)
        if isinstance(texts, str):
            texts = [texts]
        if self.config.instruction is not None:
            other = [t for t in texts or [] if isinstance(t, str) and t and t != self.config.instruction]
            if other and not self._told_override:
                logging.info(
                    "config.instruction %r is used; the batch's task %r is not (--policy.instruction=null lets "
                    "the task through).",
                    self.config.instruction,
                    other[0],
                )
                self._told_override = True
            return [self.config.instruction] * batch_size
        if texts is None:
            return None
        texts = list(texts)
        if len(texts) == 1 and batch_size > 1:
            texts = texts * batch_size
        if len(texts) != batch_size or not all(isinstance(t, str) for t in texts):
            raise ValueError(
                f"batch['task'] must be a string or a list of {batch_size} strings (one per sample), got {texts!r}."
            )
        return texts


class TCFMPModel(nn.Module):
    """The maths of TC-FMP: observation encoding, flow-matching loss, guided sampling."""

    def __init__(self, config: TCFMPConfig):
        super().__init__()
        self.config = config
        self.obs_encoder = observation_encoder_from_config(config)
        cond_dim = self.obs_encoder.output_dim
        # env_state_supervision_weight > 0: each step's image features -> the (normalised) environment state
        self.env_state_head = None
        if config.env_state_supervision_weight > 0:
            target = config.supervision_features[OBS_ENV_STATE]
            self.env_state_head = nn.Linear(self.obs_encoder.image_feature_dim, target.shape[0])
        self.clock_embedding = None
        if config.episode_clock_fps is not None:
            self.clock_embedding = TimeEmbedding(config.episode_clock_embed_dim, scale=CLOCK_SCALE)
            cond_dim += config.episode_clock_embed_dim
        if config.use_text:
            cond_dim += config.text_embed_dim
            self.null_text_embedding = nn.Parameter(torch.zeros(config.text_embed_dim))
        action_dim = config.action_feature.shape[0]
        extra = action_prefix.prefix_channels(action_dim) if config.rtc_prefix_max_delay else 0
        self.velocity_net = VelocityNetwork(
            unet=ConditionalUnet1D(
                action_dim=action_dim,
                cond_dim=cond_dim + config.time_embed_dim,
                down_dims=tuple(config.down_dims),
                kernel_size=config.kernel_size,
                n_groups=config.n_groups,
                use_film_scale_modulation=config.use_film_scale_modulation,
                input_dim=action_dim + extra,
            ),
            time_embedding=TimeEmbedding(config.time_embed_dim),
            prefix_channels=extra,
        )

    def encode_observations(self, batch: dict[str, Tensor]) -> Tensor:
        """observation.state (B, S, Ds) [+ observation.images (B, S, N, C, H, W)]
        [+ observation.environment_state (B, S, De)] -> (B, S * obs_dim), followed by the embedding of
        batch["timestamp"] (B,) when the episode clock is on."""
        return self._encode(batch)[0]

    def _encode(self, batch: dict[str, Tensor]) -> tuple[Tensor, Tensor | None]:
        """`encode_observations`, and the image features per step (B, S, F) (None without cameras)."""
        features, image_features = self.obs_encoder.encode(batch)
        if self.clock_embedding is None:
            return features, image_features
        if EPISODE_TIME not in batch:
            raise ValueError(
                f"TC-FMP with episode_clock_fps={self.config.episode_clock_fps} needs each sample's time since "
                f"its episode's reset, batch['{EPISODE_TIME}'] (B,) in seconds, which LeRobot datasets provide; "
                "this batch has none. Train on a LeRobotDataset, or set `--policy.episode_clock_fps=null`."
            )
        episode_time = batch[EPISODE_TIME].to(features).reshape(features.shape[0])
        return torch.cat([features, self.clock_embedding(episode_time)], dim=-1), image_features

    def env_state_loss(self, batch: dict[str, Tensor], image_features: Tensor) -> Tensor:
        """Per-sample mean squared error (B,) of the head's environment state from each step's image features
        (B, S, F) against the batch's (normalised) `observation.environment_state` (B, S, De)."""
        if OBS_ENV_STATE not in batch:
            raise ValueError(
                f"env_state_supervision_weight={self.config.env_state_supervision_weight} needs `{OBS_ENV_STATE}` "
                "in every training batch (the target), and this batch has none."
            )
        target = batch[OBS_ENV_STATE].to(image_features)
        if target.abs().max() > 1.5:  # MIN_MAX-normalised values lie in [-1, 1]
            raise ValueError(
                f"`{OBS_ENV_STATE}` reaches the supervision loss unnormalised (values up to "
                f"{target.abs().max().item():.3g}): the preprocessor's normaliser does not list it. lerobot-train "
                "rebuilds a loaded normaliser from the inputs and outputs only (--resume, --policy.path); train with "
                "tcfmp-train, whose processors keep `supervision_features`, or pass "
                "`--policy.env_state_supervision_weight=0`."
            )
        if target.shape[:2] != image_features.shape[:2]:
            raise ValueError(
                f"`{OBS_ENV_STATE}` must be (B, n_obs_steps, De) like the images' steps "
                f"{tuple(image_features.shape[:2])}, got {tuple(target.shape)}."
            )
        return F.mse_loss(self.env_state_head(image_features), target, reduction="none").mean(dim=(1, 2))

    def text_condition(self, text_emb: Tensor | None, keep: Tensor | None, batch_size: int) -> Tensor:
        """The text part of the conditioning, (B, D): `text_emb` (B, D) where `keep` (B,) is true (all of it
        when `keep` is None), this model's learned null embedding elsewhere and everywhere without text.
        The one place the null embedding enters, so the EMA copy samples with its own."""
        null = self.null_text_embedding.expand(batch_size, -1)
        if text_emb is None:
            return null
        if keep is None:
            return text_emb
        return torch.where(keep.unsqueeze(-1), text_emb, null)

    def conditioning(self, obs_cond: Tensor, text_emb: Tensor | None, has_text: Tensor | None = None) -> Tensor:
        """Conditioning vector c = [observation features, text part (`text_condition`)]."""
        if not self.config.use_text:
            return obs_cond
        return torch.cat([obs_cond, self.text_condition(text_emb, has_text, obs_cond.shape[0])], dim=-1)

    def compute_loss(self, batch: dict[str, Tensor], text_emb: Tensor | None, has_text: Tensor | None = None) -> Tensor:
        """Per-sample flow-matching loss (B,), padding-masked; text dropped with probability p.

        `text_emb` (B, D) sentence embeddings, `has_text` (B,) which samples have an instruction (None: all);
        samples without one, and a random `cfg_drop_prob` fraction of the others, get the null embedding.
        """
        x_1 = batch[ACTION]  # (B, T, A)
        check_action_chunk(x_1, self.config.horizon)
        obs_cond, image_features = self._encode(batch)
        if text_emb is not None:
            keep = torch.rand(x_1.shape[0], device=x_1.device) >= self.config.cfg_drop_prob  # (B,)
            has_text = keep if has_text is None else has_text & keep
        cond = self.conditioning(obs_cond, text_emb, has_text)

        x_0 = torch.randn_like(x_1)
        t = time_sampling.sample_times(
            self.config.time_sampling,
            x_1.shape[0],
            beta=self.config.time_sampling_beta,
            logit_normal=self.config.time_sampling_logit_normal,
            device=x_1.device,
            dtype=x_1.dtype,
        )
        x_t = paths.interpolate(x_0, x_1, t)
        prefix = known = None
        if self.config.rtc_prefix_max_delay:  # the first d executable actions given, left out of the loss
            delays = action_prefix.sample_delays(x_1.shape[0], self.config.rtc_prefix_max_delay, device=x_1.device)
            known = action_prefix.known_positions(delays, x_1.shape[1], self.config.n_obs_steps - 1)
            prefix = action_prefix.prefix_input(x_1, known)
        v = self.velocity_net(x_t, t, cond) if prefix is None else self.velocity_net(x_t, t, cond, prefix)
        loss = F.mse_loss(v, paths.target_velocity(x_0, x_1), reduction="none")  # (B, T, A)

        valid = None  # (B, T) positions in the loss
        if self.config.do_mask_loss_for_padding and "action_is_pad" in batch:
            valid = ~batch["action_is_pad"]
        if known is not None:
            valid = ~known if valid is None else valid & ~known
        if valid is not None:
            valid = valid.unsqueeze(-1).to(loss.dtype)  # (B, T, 1)
            loss = (loss * valid).sum(dim=(1, 2)) / (valid.sum(dim=(1, 2)) * loss.shape[-1]).clamp_min(1)
        else:
            loss = loss.mean(dim=(1, 2))
        if self.env_state_head is not None:
            loss = loss + self.config.env_state_supervision_weight * self.env_state_loss(batch, image_features)
        return loss

    def distillation_loss(
        self, batch: dict[str, Tensor], text_emb: Tensor | None, has_text: Tensor | None, teacher: "TCFMPModel"
    ) -> Tensor:
        """Per-sample squared error (B,) between this model's chunk and `teacher`'s from the same noise and
        observations: the teacher integrates its guided velocity with its own sampler (no gradient), this
        model its unguided one with `num_inference_steps` steps, differentiated through every step. The
        instruction is never dropped: a student with text is asked for the guided teacher's chunk. With
        `distill_loss_on_executed` only the executed actions (n_action_steps from index n_obs_steps - 1) count."""
        x_1 = batch[ACTION]
        check_action_chunk(x_1, self.config.horizon)
        noise = torch.randn_like(x_1)
        with torch.no_grad():
            target = teacher.sample_chunk(teacher.encode_observations(batch), text_emb, noise=noise, has_text=has_text)
        chunk = self.sample_chunk(self.encode_observations(batch), text_emb, noise=noise, has_text=has_text)
        error = F.mse_loss(chunk, target, reduction="none")
        if self.config.distill_loss_on_executed:
            start = self.config.n_obs_steps - 1
            error = error[:, start : start + self.config.n_action_steps]
        return error.mean(dim=(1, 2))

    def velocity_fn(
        self,
        obs_cond: Tensor,
        text_emb: Tensor | None,
        has_text: Tensor | None = None,
        prefix: Tensor | None = None,
    ) -> solvers.VelocityFn:
        """The (guided) velocity field for one chunk; the observation is already encoded. Samples without
        text get the null condition in both branches, which CFG leaves unchanged. `prefix` (B, T, A + 1): the
        known actions (`flow.action_prefix`), the same in both branches."""
        cond = self.conditioning(obs_cond, text_emb, has_text)
        guided = self.config.use_text and text_emb is not None and self.config.guidance_scale != 1.0
        null_cond = self.conditioning(obs_cond, None) if guided else None
        network = self.velocity_net
        if prefix is not None:
            by_rows = {len(prefix): prefix, 2 * len(prefix): prefix.repeat(2, 1, 1)}  # batched CFG stacks [x, x]

            def network(x: Tensor, t: Tensor, c: Tensor) -> Tensor:  # once per chunk above, not per solver step
                return self.velocity_net(x, t, c, by_rows[x.shape[0]])

        return guidance.guided_velocity(
            network, cond, null_cond, self.config.guidance_scale, batched=self.config.batched_cfg
        )

    def sample_chunk(
        self,
        obs_cond: Tensor,
        text_emb: Tensor | None,
        noise: Tensor | None = None,
        has_text: Tensor | None = None,
        inpaint: tuple[Tensor, Tensor, float] | None = None,
        prefix: Tensor | None = None,
    ) -> Tensor:
        """Integrate noise (t = 0) to a full chunk (B, T, A) (t = 1); drawn here, the noise is scaled by
        `noise_temperature`, an explicit `noise` is used as given. `inpaint` = (target (B, T, A), weights (T,),
        max guidance weight): RTC's guidance towards the previous chunk (`flow.inpainting`; with
        `rtc_inpainting="replacement"` the prefix replaced by its straight path instead), applied to the
        CFG-combined velocity. `prefix` (B, T, A + 1): RTC by conditioning (`flow.action_prefix`), for a
        network trained with `rtc_prefix_max_delay`; the known actions are copied into the chunk."""
        batch_size = obs_cond.shape[0]
        shape = (batch_size, self.config.horizon, self.config.action_feature.shape[0])
        if noise is None:
            noise = torch.randn(shape, device=obs_cond.device, dtype=obs_cond.dtype) * self.config.noise_temperature
        elif tuple(noise.shape) != shape:
            raise ValueError(f"`noise` must have shape {shape}, got {tuple(noise.shape)}.")
        velocity = self.velocity_fn(obs_cond, text_emb, has_text, prefix)
        cfg = self.config
        if inpaint is not None and cfg.rtc_inpainting == "replacement":
            target, weights, _ = inpaint  # no guidance weight: the prefix follows its straight path
            velocity = inpainting.replacement_velocity(velocity, target, weights, noise)
        elif inpaint is not None:
            velocity = inpainting.inpainting_velocity(velocity, *inpaint)
        times = time_grids.time_grid(
            cfg.time_grid,
            cfg.num_inference_steps,
            power=cfg.time_grid_power,
            jump=cfg.time_grid_jump,
            device=noise.device,
            dtype=noise.dtype,
        )
        chunk = solvers.integrate(velocity, noise, num_steps=cfg.num_inference_steps, method=cfg.solver, times=times)
        return chunk if prefix is None else action_prefix.apply_prefix(chunk, prefix)

    def generate_actions(
        self,
        batch: dict[str, Tensor],
        text_emb: Tensor | None,
        noise: Tensor | None = None,
        has_text: Tensor | None = None,
        inpaint: tuple[Tensor, Tensor, float] | None = None,
        prefix: Tensor | None = None,
    ) -> Tensor:
        """Observations (B, S, ...) -> the chunk's actions from the current step on, (B, H_p - H_o + 1, A)."""
        chunk = self.sample_chunk(self.encode_observations(batch), text_emb, noise, has_text, inpaint, prefix)
        return chunk[:, self.config.n_obs_steps - 1 :]  # the chunk starts at the oldest observation
