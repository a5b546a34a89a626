"""Checked loading of TC-FMP and SFP checkpoints (`from_pretrained`).

LeRobot's `PreTrainedPolicy.from_pretrained` loads `model.safetensors` with strict=False and only logs
missing keys; a shape mismatch, a garbled `config.json` and a checkpoint of another policy type all
surface as bare torch / JSON / AttributeError messages. `CheckedLoadingMixin` turns each into an
error that names the file and the fix:

- the processor files of a local checkpoint are checked first (`processor_safety`: no code runs
  from a checkpoint, and a truncated normaliser file is named);
- `config.json` that is not valid JSON or not a valid config: the file and the reason;
- a checkpoint of another type: which type it is and which class loads it;
- weights that do not fit the config: the missing/unexpected keys, each tensor whose shape differs
  and the config fields that differ from the `config.json` saved next to the weights;
- an unreadable `model.safetensors`: corrupt or truncated, re-download it.
"""

import json
import os
from collections.abc import Callable
from pathlib import Path

from torch import nn

CONFIG_NAME = "config.json"


class CheckpointMismatchError(ValueError):
    """The weights of a checkpoint do not fit the config they are loaded into."""


def load_safetensors_strict(
    lerobot_load: Callable[..., nn.Module], model: nn.Module, model_file: str, map_location: str, policy_name: str
) -> nn.Module:
    """Check keys and shapes of `model_file` against `model`, then `lerobot_load(model, model_file,
    map_location, strict)` (LeRobot's loader)."""
    saved = _saved_shapes(model_file, policy_name)
    expected = {k: tuple(v.shape) for k, v in model.state_dict().items()}
    # buffers a policy fills itself when they are still zero (e.g. TC-FMP's known-instruction embeddings, absent
    # from checkpoints trained before they existed and recomputed at the first training step)
    fillable = set(getattr(model, "fillable_buffers", ()))
    missing = sorted(expected.keys() - saved.keys() - fillable)
    unexpected = sorted(saved.keys() - expected.keys())
    reshaped = [k for k in sorted(expected.keys() & saved.keys()) if expected[k] != saved[k]]
    if missing or unexpected or reshaped:
        problems = []
        if missing or unexpected:
            problems.append(f"missing {_few(missing)}, unexpected {_few(unexpected)}")
        problems += [f"`{k}` is {saved[k]} in the file but {expected[k]} for this config" for k in reshaped[:3]]
        saved_config = Path(model_file).parent / CONFIG_NAME
        fields = _differing_fields(getattr(model, "config", None), saved_config)
        because = f" Config fields that differ from {saved_config}: {fields}." if fields else ""
        raise CheckpointMismatchError(
            f"{model_file} does not match this {policy_name} config: {'; '.join(problems)}.{because} "
            "Load it with the config.json saved next to it (or override only fields that keep the shapes, "
            "such as the solver or num_inference_steps)."
        )
    try:
        return lerobot_load(model, model_file, map_location, False)
    except Exception as e:  # safetensors raises its own error types for truncated/garbled files
        raise ValueError(_corrupt_message(policy_name, model_file, e)) from e


def _corrupt_message(policy_name: str, model_file: str, error: Exception) -> str:
    return (
        f"Could not read the {policy_name} weights {model_file}: {error}. The checkpoint is corrupt or truncated; "
        "re-download it (from_pretrained(..., force_download=True)) or re-save it from training."
    )


def _few(keys: list[str], n: int = 5) -> str:
    return f"{keys[:n]}{'...' if len(keys) > n else ''}"


def _saved_shapes(model_file: str, policy_name: str) -> dict[str, tuple[int, ...]]:
    from safetensors import safe_open

    try:
        with safe_open(model_file, framework="pt") as f:
            return {k: tuple(f.get_slice(k).get_shape()) for k in f.keys()}
    except Exception as e:  # safetensors raises its own error types for truncated/garbled files
        raise ValueError(_corrupt_message(policy_name, model_file, e)) from e


def _differing_fields(config, saved_config_file: Path) -> str:
    """'field: here vs saved' for each config field that differs from the saved config.json ('' if none)."""
    if config is None or not saved_config_file.is_file():
        return ""
    import draccus

    try:
        saved = json.loads(saved_config_file.read_text())
        current = json.loads(json.dumps(draccus.encode(config)))
    except Exception:  # an unreadable saved config: report the tensors only
        return ""
    skip = {"type", "device", "pretrained_path", "push_to_hub", "repo_id"}
    diffs = [
        f"{k}={current[k]!r} here, {saved[k]!r} saved"
        for k in sorted(current.keys() & saved.keys())
        if k not in skip and current[k] != saved[k]
    ]
    return "; ".join(diffs)


def read_policy_config(pretrained_name_or_path, hub_kwargs: dict):
    """LeRobot's `PreTrainedConfig.from_pretrained`, with unreadable or invalid config.json named."""
    from draccus.utils import ParsingError

    from lerobot.configs.policies import PreTrainedConfig

    where = (
        Path(pretrained_name_or_path) / CONFIG_NAME
        if os.path.isdir(pretrained_name_or_path)
        else f"{CONFIG_NAME} of {pretrained_name_or_path}"
    )
    try:
        return PreTrainedConfig.from_pretrained(pretrained_name_or_path, **hub_kwargs)
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ValueError(
            f"{where} is not valid JSON ({e}): the checkpoint is corrupt or truncated; re-download it."
        ) from e
    except FileNotFoundError:
        raise
    except (ValueError, TypeError, ParsingError) as e:
        if type(e).__module__.startswith("huggingface_hub"):
            raise  # hub / cache errors keep their own type and message
        cause = f" ({e.__cause__})" if e.__cause__ is not None else ""  # draccus hides the config's message
        raise ValueError(f"{where} is not a valid policy config: {e}{cause}") from e


class CheckedLoadingMixin:
    """`from_pretrained` and `_load_as_safetensor` with the checks of this module; mix in before
    `PreTrainedPolicy`. Needs `config_class` (its `policy_label` names the policy in messages) and `name`."""

    @classmethod
    def from_pretrained(cls, pretrained_name_or_path, *, config=None, **kwargs):
        from lerobot_tcfmp.processor_safety import check_processor_files

        if os.path.isdir(pretrained_name_or_path):
            check_processor_files(pretrained_name_or_path)
        if config is None:
            hub_keys = (
                "force_download",
                "resume_download",
                "proxies",
                "token",
                "cache_dir",
                "local_files_only",
                "revision",
                "cli_overrides",
            )
            config = read_policy_config(pretrained_name_or_path, {k: kwargs[k] for k in hub_keys if k in kwargs})
        if not isinstance(config, cls.config_class):
            raise TypeError(
                f"{pretrained_name_or_path} is a `{getattr(config, 'type', type(config).__name__)}` checkpoint "
                f"({type(config).__name__}), not `{cls.name}`: load it with that policy's class, e.g. "
                "`lerobot.policies.factory.get_policy_class(config.type).from_pretrained(...)`, or "
                "`--policy.path=...` alone (LeRobot picks the class from config.json)."
            )
        return super().from_pretrained(pretrained_name_or_path, config=config, **kwargs)

    @classmethod
    def _load_as_safetensor(cls, model, model_file: str, map_location: str, strict: bool):
        """LeRobot's loader, with a corrupt file and missing/unexpected/reshaped weights turned into clear errors."""
        return load_safetensors_strict(
            super()._load_as_safetensor, model, model_file, map_location, cls.config_class.policy_label
        )
