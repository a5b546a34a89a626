"""The uniform average of the weights of several checkpoints of one training run (stochastic weight
averaging done offline, Izmailov et al. 2018), written as a pretrained_model folder LeRobot loads.

A diagnostic for issue 14: on the insertion task the success rate of one run's checkpoints jumps between
neighbours (e.g. 60 % at 4k and 10 % at 8k steps, with EMA 0.999 and a cosine schedule), so averaging the
weights of the last checkpoints tells whether a wider average than the EMA's ~1000 steps would be stabler.
`torch.optim.swa_utils` averages online during training; averaging saved files needs only the mean of
their tensors, done here.

Every floating-point tensor of `model.safetensors` (the trained weights and their EMA) is averaged; integer
tensors (the EMA's `n_averaged` counter) are taken from the last checkpoint. The other files (config,
processors with the normaliser statistics) must be byte-identical across the checkpoints, which holds for
checkpoints of one run; anything else is refused, since averaging weights trained on other data or another
architecture is meaningless.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import torch
from safetensors.torch import load_file, save_file

MODEL_FILE = "model.safetensors"
PROVENANCE_FILE = "averaged_from.json"  # written into the averaged folder: the checkpoints it averages
# Files that differ between checkpoints of one run only by what they record about the step.
IGNORED_FILES = ("train_config.json", PROVENANCE_FILE)


def _other_files(folder: Path) -> list[str]:
    """Names of the files of a pretrained_model folder besides its weights and provenance."""
    if not (folder / MODEL_FILE).is_file():
        raise FileNotFoundError(f"{folder} holds no {MODEL_FILE}: pass pretrained_model folders")
    return sorted(p.name for p in folder.iterdir() if p.is_file() and p.name not in (MODEL_FILE, PROVENANCE_FILE))


def _check_same_files(checkpoints: list[Path]) -> list[str]:
    """Names of the non-weight files of the first checkpoint, after checking each one is byte-identical in
    all the others."""
    first = checkpoints[0]
    names = _other_files(first)
    for other in checkpoints[1:]:
        other_names = _other_files(other)
        if other_names != names:
            raise ValueError(f"{first} and {other} hold different files ({names} vs {other_names})")
        for name in names:
            if name not in IGNORED_FILES and (first / name).read_bytes() != (other / name).read_bytes():
                raise ValueError(
                    f"{name} differs between {first} and {other}: only checkpoints of one training run "
                    "(same config and normaliser statistics) can be averaged"
                )
    return names


def average_state_dicts(state_dicts: list[dict[str, torch.Tensor]]) -> dict[str, torch.Tensor]:
    """Mean of each floating-point tensor over the state dicts (in float64, cast back); non-float tensors
    from the last one. All must have the same keys and shapes."""
    if not state_dicts:
        raise ValueError("nothing to average: no state dicts")
    keys = set(state_dicts[0])
    for sd in state_dicts[1:]:
        if set(sd) != keys:
            raise ValueError(f"the checkpoints hold different tensors: {sorted(keys ^ set(sd))[:5]} ...")
    out = {}
    for key, last in state_dicts[-1].items():
        tensors = [sd[key] for sd in state_dicts]
        if any(t.shape != last.shape for t in tensors):
            raise ValueError(f"{key}: shapes differ across checkpoints {[tuple(t.shape) for t in tensors]}")
        if last.is_floating_point():
            out[key] = torch.stack([t.double() for t in tensors]).mean(0).to(last.dtype)
        else:
            out[key] = last.clone()
    return out


def average_checkpoints(checkpoints: list[Path], out: Path) -> Path:
    """Write the average of `checkpoints` (pretrained_model folders of one run) to `out`, a new
    pretrained_model folder whose other files are copies of the last checkpoint's; returns `out`."""
    checkpoints = [Path(c) for c in checkpoints]
    if len(checkpoints) < 2:
        raise ValueError(f"averaging needs at least two checkpoints, got {len(checkpoints)}")
    names = _check_same_files(checkpoints)
    averaged = average_state_dicts([load_file(str(c / MODEL_FILE)) for c in checkpoints])
    tmp = out.with_name(f".{out.name}.partial")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    for name in names:
        shutil.copy2(checkpoints[-1] / name, tmp / name)
    save_file(averaged, str(tmp / MODEL_FILE), metadata={"format": "pt"})
    (tmp / PROVENANCE_FILE).write_text(json.dumps({"checkpoints": [str(c) for c in checkpoints]}, indent=2) + "\n")
    shutil.rmtree(out, ignore_errors=True)
    tmp.rename(out)
    return out
