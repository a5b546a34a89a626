"""Validation and dtype conversion of one `select_action` step, shared by TC-FMP and SFP.

Everything is checked before a queue changes, so a rejected call leaves the policy as it was and the
next valid call works. Conversions are the ones LeRobot's env pipeline applies
(`lerobot.envs.utils.preprocess_observation`): numeric state -> float32, uint8 images (channel-first or
channel-last) -> float32 in [0, 1]. Anything else (bool, complex, non-uint8 integer images) is
rejected with the key, the dtype got and the dtypes accepted. A robot must never be sent a NaN, so
non-finite observations are rejected too.

A float image in 0..255 (not scaled to [0, 1]) is rejected: LeRobot's images are float in [0, 1] before the
pre-processor, which normalises them (`normalization_mapping["VISUAL"]`, MEAN_STD by default) before they reach
`select_action`. With IDENTITY a valid image stays at most 1 (`RAW_IMAGE_LIMIT` = 1.5 leaves room for a
resampling overshoot); with MEAN_STD, MIN_MAX or quantiles a [0, 1] image exceeds `NORMALISED_IMAGE_LIMIT` = 100
only where the training images' channel std (or range) is below about 0.01 (2.5 grey levels), while a 0..255 image
exceeds it wherever a pixel is above about 51: the std of values in [0, 1] is at most 0.5, their range at most 1.
uint8 images are converted as above and never hit the check.
"""

import numpy as np
import torch
from torch import Tensor

from lerobot.configs import NormalizationMode
from lerobot.utils.constants import OBS_ENV_STATE, OBS_STATE

from lerobot_tcfmp.queues import check_batch_size

_HINTS = {
    OBS_STATE: "Check the env's features_map and the policy's input_features.",
    OBS_ENV_STATE: "For gym-pusht use `--env.obs_type=environment_state_agent_pos`.",
}
# Largest value a float image may hold at `select_action`: raw [0, 1] (VISUAL: IDENTITY) or normalised (any other
# mode); see the module docstring.
RAW_IMAGE_LIMIT = 1.5
NORMALISED_IMAGE_LIMIT = 100.0


def _image_hint(shape: tuple[int, ...]) -> str:
    return (
        f"Render the env at the training size, e.g. for this plugin's envs `--env.observation_height={shape[1]} "
        f"--env.observation_width={shape[2]}` (gym-pusht's observations are 96 x 96: train on 96 x 96 images)."
    )


def expected_step_shapes(config) -> dict[str, tuple[int, ...]]:
    """key -> per-sample shape of every observation `select_action` needs (state, env state, cameras)."""
    shapes = {OBS_STATE: tuple(config.robot_state_feature.shape)}
    if config.env_state_feature is not None:
        shapes[OBS_ENV_STATE] = tuple(config.env_state_feature.shape)
    shapes.update({k: tuple(ft.shape) for k, ft in config.image_features.items()})
    return shapes


def prepare_step_inputs(batch: dict, config, queues: dict, dtype: torch.dtype = torch.float32) -> dict:
    """A shallow copy of `batch` with every observation checked and converted to `dtype`.

    Raises:
        ValueError: a key is missing or not numeric, a shape or batch size is wrong, a dtype cannot be
            converted, or a value is NaN/inf. Nothing is modified.
    """
    images = set(config.image_features)
    out = dict(batch)
    batch_size = None
    for key, shape in expected_step_shapes(config).items():
        x = _convert(key, batch.get(key), shape, is_image=key in images, dtype=dtype)
        if batch_size is not None and x.shape[0] != batch_size:
            raise ValueError(
                f"`{key}` has batch size {x.shape[0]} but `{OBS_STATE}` has {batch_size}: every observation "
                "of one step must come from the same environments."
            )
        batch_size = x.shape[0]
        _check_finite(key, x)
        if key in images and not _is_uint8(batch[key]):
            _check_image_scale(key, x, config.normalization_mapping.get("VISUAL", NormalizationMode.IDENTITY))
        out[key] = x
    check_batch_size(queues, batch_size)
    return out


def _shape_error(key: str, shape: tuple[int, ...], got, is_image: bool) -> ValueError:
    hint = _image_hint(shape) if is_image else _HINTS.get(key, "")
    return ValueError(
        f"select_action expects `{key}` of shape (B, {', '.join(map(str, shape))}) for one step, got {got}. {hint}"
    )


def _convert(key: str, x, shape: tuple[int, ...], is_image: bool, dtype: torch.dtype) -> Tensor:
    if isinstance(x, np.ndarray):
        x = torch.from_numpy(x)
    if not isinstance(x, Tensor):
        raise _shape_error(key, shape, None if x is None else type(x).__name__, is_image)
    if is_image and x.dtype == torch.uint8:
        channels_last = (shape[1], shape[2], shape[0])
        if x.ndim == 4 and tuple(x.shape[1:]) == channels_last and tuple(x.shape[1:]) != shape:
            x = x.permute(0, 3, 1, 2).contiguous()  # (B, H, W, C) -> (B, C, H, W), as LeRobot's env pipeline
        x = x.to(dtype) / 255.0
    elif x.dtype == torch.bool or x.is_complex() or (is_image and not x.is_floating_point()):
        accepted = "float32 in [0, 1] or uint8 in [0, 255]" if is_image else "a real float or integer dtype"
        raise ValueError(f"`{key}` has dtype {x.dtype}; select_action accepts {accepted} (converted to {dtype}).")
    else:
        x = x.to(dtype)
    if x.ndim != len(shape) + 1 or tuple(x.shape[1:]) != shape:
        raise _shape_error(key, shape, tuple(x.shape), is_image)
    return x


def _check_finite(key: str, x: Tensor) -> None:
    finite = torch.isfinite(x)
    if not bool(finite.all()):
        rows = (~finite).reshape(x.shape[0], -1).any(dim=1).nonzero().flatten().tolist()
        raise ValueError(
            f"`{key}` has NaN or inf values (batch rows {rows[:8]}{' ...' if len(rows) > 8 else ''}); "
            "a policy must never turn them into robot commands, so nothing was queued. Check the sensor "
            "or the env, then call select_action again (the policy state is unchanged)."
        )


def _is_uint8(x) -> bool:
    return x.dtype == (torch.uint8 if isinstance(x, Tensor) else np.uint8)


def _check_image_scale(key: str, x: Tensor, mode) -> None:
    """Raise a ValueError if a float image (B, C, H, W) looks like 0..255 instead of [0, 1] (module docstring)."""
    mode = NormalizationMode(mode)
    limit = RAW_IMAGE_LIMIT if mode is NormalizationMode.IDENTITY else NORMALISED_IMAGE_LIMIT
    peak = float(x.max())
    if peak > limit:
        where = (
            "the policy reads images unnormalised (VISUAL: IDENTITY), so they must be in [0, 1]"
            if mode is NormalizationMode.IDENTITY
            else f"a [0, 1] image normalised with {mode.value} stays far below {limit:g}"
        )
        raise ValueError(
            f"`{key}` reaches {peak:.4g}, but {where}: it looks like a 0..255 image. Scale float images to "
            "[0, 1] (divide by 255) before the pre-processor, or pass the env's uint8 frames through LeRobot's "
            "image processing (`lerobot.envs.utils.preprocess_observation`); nothing was queued."
        )


def check_actions_finite(actions: Tensor, policy_name: str) -> None:
    """Raise FloatingPointError if a generated chunk (B, H_a, A) holds NaN/inf (finite inputs, bad weights)."""
    if not bool(torch.isfinite(actions).all()):
        raise FloatingPointError(
            f"{policy_name} produced non-finite actions from finite observations, so none was queued: the "
            "weights are non-finite (a diverged run?) or a config value overflows; reload a good checkpoint."
        )
