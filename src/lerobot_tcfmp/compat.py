"""What differs between the LeRobot releases this plugin supports (0.6.1 and 0.7.x), in one place.

Everything else in the package is written once, against the API both releases share. Each difference is
detected from the installed LeRobot (a field, a parameter, an attribute), not from its version number, so
a patch release on either line needs no edit here. The differences (docs/lerobot_0.7.1_api_diff.md):

- Training tracker: 0.6.1's `--wandb.*` became `--trackio.*` in 0.7 (`disable_tracking_flag`). The configs in
  configs/ hold 0.7's `trackio` section; tcfmp-train renames it to `wandb` for 0.6.1 (`config_path_args`), so
  on 0.6.1 pass them to tcfmp-train, not lerobot-train.
- `lerobot.common.train_utils.save_checkpoint` lost `num_processes` and `batch_size` in 0.7
  (`save_checkpoint` passes what the installed one takes).
- Envs: 0.6.1 builds gym vector envs with `EnvConfig.create_envs`; 0.7 builds a `lerobot.sim.LocalVectorEnv`
  from `EnvConfig.sim_settings()`, keyed by task instead of env type, with LeRobot-keyed ("canonical")
  observations, and takes the policy's instruction only from the settings' `instruction`
  (`SIM_ENVS`, `gym_sim_settings`, `only_env`, `policy_observation`).
- gym-pusht's config: 0.6.1's `PushtEnv(observation_height=, observation_width=)` is 0.7's `PushtEnvConfig`
  without the image size (gym-pusht renders 96 x 96 either way) (`pusht_env_config`, `pusht_eval_flags`).
- lerobot-eval on a state-only env: 0.7 records videos from the observation's image, so an env without one
  fails ("This environment exposes no RGB observation") unless `--eval.recording=true`, which turns videos
  off; recording then needs all episodes in one batch (`eval_batch_flags`).
- Hub push: 0.6.1 uploads the policy in one commit, 0.7 in several (`hub_model_commit_messages`).

`python -m lerobot_tcfmp.compat --eval-flags OBS_TYPE N_EPISODES BATCH_SIZE` prints the lerobot-eval flags for
gym-pusht (shell scripts use it); `--train-flags` the lerobot-train ones; `--version` the installed release.
"""

from __future__ import annotations

import argparse
import atexit
import dataclasses
import functools
import importlib.util
import inspect
import json
import logging
import os
import tempfile
from importlib.metadata import version
from pathlib import Path

from packaging.version import Version

from lerobot.envs import configs as env_configs

LEROBOT_VERSION = Version(version("lerobot"))

# 0.7: `make_env` builds every env from `sim_settings()` (and refuses a `create_envs` override).
SIM_ENVS = hasattr(env_configs.EnvConfig, "sim_settings")

PushtEnvConfig = getattr(env_configs, "PushtEnvConfig", None) or env_configs.PushtEnv
_PUSHT_FIELDS = {f.name for f in dataclasses.fields(PushtEnvConfig)}
PUSHT_IMAGE_SIZE = 96  # the converted demonstrations' frames; gym-pusht's own observation size


# The training-side differences import LeRobot's training stack (torch, the policies), so they are looked up
# on first use: the env configs import this module and must stay cheap.
@functools.cache
def tracker() -> str:
    """The training tracker's config section: "trackio" (0.7) or "wandb" (0.6.1)."""
    from lerobot.configs.train import TrainPipelineConfig

    return "trackio" if "trackio" in {f.name for f in dataclasses.fields(TrainPipelineConfig)} else "wandb"


def disable_tracking_flag() -> str:
    """The lerobot-train / tcfmp-train flag that turns the tracker off."""
    return f"--{tracker()}.enable=false"


# The fields 0.6.1's `WandBConfig` and 0.7's `TrackioConfig` share, the only ones the project's configs set.
SHARED_TRACKER_FIELDS = ("enable", "disable_artifact", "project")


def train_config_for_installed_lerobot(config: dict, section: str | None = None) -> dict | None:
    """A `--config_path` JSON (parsed) with 0.7's `trackio` section renamed to 0.6.1's `wandb` when the
    installed LeRobot's tracker section is `section` (default: `tracker()`) = "wandb"; None when nothing
    needs to change.

    The configs in configs/ hold `trackio` with the fields both trackers share: 0.7 reads them as they
    are (an old `wandb` section would be migrated with a "legacy `wandb` section" warning), while 0.6.1's
    draccus refuses the unknown field, so tcfmp-train hands 0.6.1 the shared fields as `wandb` (fields
    0.6.1 does not have are dropped with a warning, as 0.7 does the other way).
    """
    if (section or tracker()) != "wandb" or "trackio" not in config or "wandb" in config:
        return None
    converted = dict(config)
    trackio = converted.pop("trackio") or {}
    dropped = sorted(set(trackio) - set(SHARED_TRACKER_FIELDS))
    if dropped:
        logging.warning("LeRobot %s has no trackio: dropped `trackio` fields %s.", LEROBOT_VERSION, dropped)
    converted["wandb"] = {k: trackio[k] for k in SHARED_TRACKER_FIELDS if k in trackio}
    return converted


def config_path_args(argv: list[str]) -> list[str]:
    """`argv` (a lerobot-train command line) with `--config_path=<file>.json` replaced by a converted copy
    (`train_config_for_installed_lerobot`; a temporary file removed at exit) when the installed LeRobot
    needs one; otherwise `argv` unchanged."""
    prefix = "--config_path="
    for i, arg in enumerate(argv):
        path = Path(arg[len(prefix) :]) if arg.startswith(prefix) else None
        if path is None or path.suffix != ".json" or not path.is_file():
            continue
        converted = train_config_for_installed_lerobot(json.loads(path.read_text()))
        if converted is None:
            return argv
        fd, name = tempfile.mkstemp(prefix=f"{path.stem}_", suffix=".json")
        with os.fdopen(fd, "w") as f:
            json.dump(converted, f, indent=2)
        atexit.register(os.remove, name)
        return [*argv[:i], prefix + name, *argv[i + 1 :]]
    return argv


@functools.cache
def hub_model_commit_messages() -> frozenset[str]:
    """The commit messages of a policy push (`--policy.push_to_hub=true`) on the installed LeRobot."""
    from lerobot.common import train_utils

    if hasattr(train_utils, "publish_trained_model"):
        return frozenset({"Upload policy", "Upload model card and train config"})
    return frozenset({"Upload policy weights, train config and readme"})


# LeRobot 0.7's asynchronous inference (`lerobot-rollout --inference.type=rtc|remote`, `lerobot-policy-server`):
# a policy declares how it serves chunks with `chunk_inference_spec()`; 0.6.1 has none of it.
CHUNK_INFERENCE = importlib.util.find_spec("lerobot.policies.chunk") is not None


def chunk_policy_spec(prediction_steps: int, execution_steps: int, rtc: bool):
    """LeRobot's `ChunkPolicySpec` for a policy serving whole chunks from the current observation, with
    guided RTC if `rtc`; a RuntimeError naming the fix on a LeRobot without asynchronous inference."""
    if not CHUNK_INFERENCE:
        raise RuntimeError(
            f"Asynchronous chunk inference (lerobot-rollout --inference.type=rtc|remote, lerobot-policy-server) "
            f"needs LeRobot >= 0.7 (installed {LEROBOT_VERSION}): pip install 'lerobot>=0.7.1', or use "
            "synchronous inference (lerobot-eval, or lerobot-rollout's default --inference.type=sync on 0.7)."
        )
    from lerobot.policies.chunk import ChunkPolicySpec, ExecutionMode

    modes = (ExecutionMode.CHUNK, ExecutionMode.RTC_GUIDED) if rtc else (ExecutionMode.CHUNK,)
    return ChunkPolicySpec(prediction_steps=prediction_steps, execution_steps=execution_steps, modes=modes)


def save_checkpoint(*, cfg, **kwargs) -> None:
    """`lerobot.common.train_utils.save_checkpoint` for one process; 0.6.1 also wants the process count and
    batch size, which 0.7 reads from `cfg`."""
    from lerobot.common import train_utils

    accepted = inspect.signature(train_utils.save_checkpoint).parameters
    extra = {"num_processes": 1, "batch_size": cfg.batch_size}
    kwargs.update({k: v for k, v in extra.items() if k in accepted})
    train_utils.save_checkpoint(cfg=cfg, **kwargs)


def pusht_env_config(obs_type: str, episode_length: int = 300):
    """LeRobot's own gym-pusht `EnvConfig` with 96 x 96 observations."""
    size = (
        {"observation_height": PUSHT_IMAGE_SIZE, "observation_width": PUSHT_IMAGE_SIZE}
        if "observation_height" in _PUSHT_FIELDS
        else {}
    )
    return PushtEnvConfig(obs_type=obs_type, episode_length=episode_length, **size)


def pusht_eval_flags(obs_type: str, n_episodes: int, batch_size: int) -> list[str]:
    """lerobot-eval flags for `--env.type=pusht` at the demonstrations' image size, `batch_size` envs at a time."""
    flags = [f"--env.obs_type={obs_type}", "--eval.use_async_envs=false"]
    if "observation_height" in _PUSHT_FIELDS:
        flags += [f"--env.observation_height={PUSHT_IMAGE_SIZE}", f"--env.observation_width={PUSHT_IMAGE_SIZE}"]
    return flags + eval_batch_flags(obs_type.startswith("pixels"), n_episodes, batch_size)


def eval_batch_flags(has_image: bool, n_episodes: int, batch_size: int) -> list[str]:
    """lerobot-eval's batch flags. For an env whose observation has no image, 0.7 cannot make videos (they are
    taken from the observation), so they are turned off by `--eval.recording=true`, which writes the rollouts
    as small datasets under `output_dir/recordings`; recording then needs every episode in one batch (each
    batch would create the same recording folder again)."""
    if has_image or not SIM_ENVS:
        return [f"--eval.batch_size={batch_size}"]
    return ["--eval.recording=true", f"--eval.batch_size={n_episodes}"]


def gym_sim_settings(cfg, *, control_mode: str, instruction: str | None) -> dict:
    """The `sim_settings()` of a gym env built by `gym.make(cfg.gym_id, **cfg.gym_kwargs)` (0.7): the
    instruction becomes the env's `task_description`, the text lerobot-eval gives the policy. Built from
    public fields, as 0.7's own `EnvConfig.sim_settings` default builds it."""
    kwargs = {"gym_id": cfg.gym_id, "gym_kwargs": cfg.gym_kwargs, "disable_env_checker": cfg.disable_env_checker}
    if instruction is not None:
        kwargs["instruction"] = instruction
    return {
        "type": "gym",
        "task": cfg.task,
        "fps": cfg.fps,
        "control_mode": control_mode,
        "semantics": f"{cfg.type}-{control_mode.replace('_', '-')}-v1",
        "state_names": (),
        "action_names": (),
        "kwargs": kwargs,
    }


def only_env(envs: dict):
    """The vector env of `make_env(cfg, ...)` for a single-task config (0.6.1 keys it by env type, 0.7 by task)."""
    vector_envs = [env for suite in envs.values() for env in suite.values()]
    if len(vector_envs) != 1:
        raise ValueError(f"expected one task's vector env, got {len(vector_envs)}")
    return vector_envs[0]


def policy_observation(vector_env, observation: dict) -> dict:
    """A vector env's observation as the policy's batch (LeRobot keys, torch tensors), as lerobot-eval
    converts it: 0.7's sim envs already use LeRobot keys, gym envs are mapped by `preprocess_observation`."""
    from lerobot.envs import utils as env_utils

    if vector_env.metadata.get("canonical_observations"):
        return env_utils.prepare_canonical_observation(observation)
    return env_utils.preprocess_observation(observation)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description="Print the installed LeRobot's flags for this plugin's scripts.")
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--version", action="store_true", help="the installed LeRobot version")
    g.add_argument("--train-flags", action="store_true", help="lerobot-train flags (tracking off)")
    g.add_argument(
        "--eval-flags",
        nargs=3,
        metavar=("OBS_TYPE", "N_EPISODES", "BATCH_SIZE"),
        help="lerobot-eval flags for --env.type=pusht",
    )
    args = p.parse_args(argv)
    if args.version:
        print(LEROBOT_VERSION)
    elif args.train_flags:
        print(disable_tracking_flag())
    else:
        obs_type, n_episodes, batch_size = args.eval_flags[0], int(args.eval_flags[1]), int(args.eval_flags[2])
        print(" ".join(pusht_eval_flags(obs_type, n_episodes, batch_size)))


if __name__ == "__main__":
    main()
