"""The environment every benchmark and experiment script runs in; import it first (ruff's isort puts it first).

Offline (the hub is never contacted: models, configs and datasets are local), no Weights & Biases, and tqdm bars
without an explicit `disable=` quiet (progress is logged instead). Each is a default: a variable the caller set
wins. Set on import, because huggingface_hub and tqdm read them when they are first imported; the `tcfmp-train`
and `lerobot-*` subprocesses a runner starts inherit them.
"""

import os

DEFAULTS = {
    "HF_HUB_OFFLINE": "1",
    "HF_DATASETS_OFFLINE": "1",
    "WANDB_MODE": "disabled",
    "TQDM_DISABLE": "1",
}

for _name, _value in DEFAULTS.items():
    os.environ.setdefault(_name, _value)
