"""Check a checkpoint's processor files before LeRobot builds them: no code runs from a checkpoint.

LeRobot 0.6.1's `DataProcessorPipeline.from_pretrained` resolves a step written as
`{"class": "module.Name", "config": {...}}` by importing `module` and calling `Name(**config)`, and
checks that the result is a `ProcessorStep` only afterwards. So a downloaded
`policy_preprocessor.json` naming e.g. `subprocess.Popen` runs a command when the processors are
loaded (`make_pre_post_processors(..., pretrained_path=...)`, `lerobot-eval --policy.path=...`).
LeRobot 0.7.1 refuses classes outside `lerobot.*` unless `trust_remote_code=True` and checks the
class before instantiating it (see docs/hub.md).

`check_processor_files` reads the JSON (and the safetensors headers of the state files) only, and
accepts a step only if it names a class of LeRobot's `ProcessorStepRegistry`: by `registry_name`,
or by a `class` path equal to a registered class's module path. TC-FMP and SFP run it in
`from_pretrained` on local checkpoints and `tcfmp-train` runs it before loading a pretrained
path's processors; call it yourself before loading an untrusted hub id.
"""

import json
from pathlib import Path

from lerobot.utils.constants import POLICY_POSTPROCESSOR_DEFAULT_NAME, POLICY_PREPROCESSOR_DEFAULT_NAME

PROCESSOR_CONFIG_NAMES = (f"{POLICY_PREPROCESSOR_DEFAULT_NAME}.json", f"{POLICY_POSTPROCESSOR_DEFAULT_NAME}.json")


class ProcessorFileError(ValueError):
    """A processor file names a step class outside LeRobot's processor registry, or cannot be read."""


def registered_step_classes() -> dict[str, type]:
    """LeRobot's registered processor steps: registry name -> class (importing `lerobot.processor`
    registers the built-in ones; plugins register theirs on import)."""
    import lerobot.processor  # noqa: F401  (registers the built-in steps)
    from lerobot.processor.pipeline import ProcessorStepRegistry

    return {name: ProcessorStepRegistry.get(name) for name in ProcessorStepRegistry.list()}


def check_processor_config(config, source: str) -> None:
    """Raise ProcessorFileError unless every step of a processor JSON (parsed) is a registered class."""
    if not isinstance(config, dict) or not isinstance(config.get("steps"), list):
        raise ProcessorFileError(f"{source} is not a processor config (no 'steps' list).")
    registered = registered_step_classes()
    paths = {f"{c.__module__}.{c.__qualname__}" for c in registered.values()}
    for i, step in enumerate(config["steps"]):
        if not isinstance(step, dict):
            raise ProcessorFileError(f"{source}: step {i} is not an object: {step!r}.")
        if "registry_name" in step:
            name = step["registry_name"]
            if name not in registered:
                raise ProcessorFileError(
                    f"{source}: step {i} names registry_name {name!r}, which no imported package registered; "
                    f"known steps: {sorted(registered)}. Install the plugin that defines it if you trust it."
                )
        elif step.get("class") not in paths:
            raise ProcessorFileError(
                f"{source}: step {i} names class {step.get('class')!r}, which is not a registered LeRobot "
                "processor step. LeRobot 0.6.1 would import and call it before checking its type, running "
                "code from the checkpoint; it was not loaded. Do not use this checkpoint unless you trust its "
                "author and have read the file."
            )


def check_processor_files(pretrained_name_or_path: str | Path, **hub_kwargs) -> list[Path]:
    """Check the processor JSON files (and their state files) of a checkpoint directory or hub id.

    Missing processor files are skipped (a policy saved without processors). For a hub id only the JSON
    files are downloaded (`hub_kwargs`: revision, token, cache_dir, local_files_only, ...). Returns the
    checked JSON paths.

    Raises:
        ProcessorFileError: a step names a class outside LeRobot's registry, or a file is not
            valid JSON / safetensors (the message names the file).
    """
    checked = []
    for name in PROCESSOR_CONFIG_NAMES:
        path = _resolve(pretrained_name_or_path, name, hub_kwargs)
        if path is None:
            continue
        try:
            config = json.loads(path.read_text())
        except (UnicodeDecodeError, json.JSONDecodeError) as e:
            raise ProcessorFileError(
                f"{path} is not valid JSON ({e}): the checkpoint is corrupt or truncated; re-download it."
            ) from e
        check_processor_config(config, str(path))
        for step in config["steps"]:
            state = step.get("state_file")
            if state and (path.parent / state).exists():
                _check_safetensors_file(path.parent / state)
        checked.append(path)
    return checked


def _resolve(pretrained_name_or_path, filename: str, hub_kwargs: dict) -> Path | None:
    local = Path(pretrained_name_or_path)
    if local.is_dir():
        return local / filename if (local / filename).is_file() else None
    from huggingface_hub import hf_hub_download
    from huggingface_hub.errors import EntryNotFoundError

    try:
        return Path(hf_hub_download(repo_id=str(pretrained_name_or_path), filename=filename, **hub_kwargs))
    except EntryNotFoundError:
        return None


def _check_safetensors_file(path: Path) -> None:
    from safetensors.torch import load_file

    try:
        load_file(str(path))  # normalisation statistics: a few small tensors
    except Exception as e:  # safetensors raises its own error types for truncated/garbled files
        raise ProcessorFileError(
            f"Could not read the processor state file {path}: {e}. The checkpoint is corrupt or truncated; "
            "re-download it or re-save it from training."
        ) from e
