"""Strict, corrupt-safe loading of a policy's `model.safetensors`.

LeRobot's `PreTrainedPolicy._load_as_safetensor` loads with strict=False and only logs missing keys,
and a truncated file surfaces as a bare safetensors error. This turns both into errors that say what to do.
"""

from collections.abc import Callable

from torch import nn


def load_safetensors_strict(
    lerobot_load: Callable[..., nn.Module], model: nn.Module, model_file: str, map_location: str, policy_name: str
) -> nn.Module:
    """`lerobot_load(model, model_file, map_location, strict)` (LeRobot's loader), then check the keys."""
    try:
        model = lerobot_load(model, model_file, map_location, False)
    except Exception as e:  # safetensors raises its own error types for truncated/garbled files
        raise ValueError(
            f"Could not read the {policy_name} weights {model_file}: {e}. The checkpoint is corrupt or truncated; "
            "re-download it (from_pretrained(..., force_download=True)) or re-save it from training."
        ) from e
    from safetensors import safe_open

    with safe_open(model_file, framework="pt") as f:
        saved = set(f.keys())
    expected = set(model.state_dict())
    missing, unexpected = sorted(expected - saved), sorted(saved - expected)
    if missing or unexpected:
        raise ValueError(
            f"{model_file} does not match this {policy_name} config: missing {missing[:5]}"
            f"{'...' if len(missing) > 5 else ''}, unexpected {unexpected[:5]}"
            f"{'...' if len(unexpected) > 5 else ''}. Load it with the config.json saved next to it."
        )
    return model
