"""Checkpoints and the Hub, tested up to the network boundary.

A loopback Hub stand-in (tests/fake_hub.py) receives the real huggingface_hub 1.33 traffic:

- push: `lerobot-train ... --policy.push_to_hub=true --policy.repo_id=tester/tcfmp-tiny` (LeRobot's own
  `push_model_to_hub` + the processors' `push_to_hub`), in a subprocess pointed at the fake hub;
- pull: `TCFMPPolicy.from_pretrained("tester/tcfmp-tiny")` and `make_pre_post_processors(...,
  pretrained_path="tester/tcfmp-tiny")` in a fresh subprocess with an empty cache, then again with
  `HF_HUB_OFFLINE=1` from that cache, compared tensor by tensor and action by action with the local
  checkpoint directory;
- corrupt or missing weights fail `from_pretrained` with a message that names the file.

huggingface_hub reads HF_ENDPOINT / HF_HUB_OFFLINE / HF_HUB_CACHE at import, so every client runs in a
subprocess with its environment set explicitly (tests/conftest.py makes this process offline).
"""

import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path
from types import SimpleNamespace

import pytest
import torch
from safetensors.torch import load_file

from lerobot_tcfmp import compat

from fake_hub import FakeHub

pytestmark = pytest.mark.lerobot_cli  # also run under LeRobot 0.6.1 in CI

REPO_ID = "tester/tcfmp-tiny"
TINY = ["--policy.down_dims=[16,32]", "--policy.n_groups=4", "--policy.time_embed_dim=16"]
BIN = Path(sys.executable).parent


def _run(cmd: list[str], env: dict[str, str], timeout: float = 240) -> subprocess.CompletedProcess:
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, (
        f"{' '.join(map(str, cmd[:3]))} ... failed ({proc.returncode}):\n"
        f"--- stdout ---\n{proc.stdout[-4000:]}\n--- stderr ---\n{proc.stderr[-8000:]}"
    )
    return proc


def _offline_env(base: dict[str, str]) -> dict[str, str]:
    env = dict(base)
    env["HF_HUB_OFFLINE"] = "1"
    return env


@pytest.fixture(scope="module")
def hub():
    with FakeHub() as fake:
        yield fake


@pytest.fixture(scope="module")
def pushed(hub, tmp_path_factory) -> SimpleNamespace:
    """A 2-step tiny training run that pushes to the fake hub through lerobot-train."""
    root = tmp_path_factory.mktemp("hub")
    dataset = root / "pusht"
    base_env = {**os.environ, "WANDB_MODE": "disabled"}
    _run(
        [
            str(BIN / "tcfmp-convert-pusht"),
            "--root",
            str(dataset),
            "--episodes",
            "2",
            "--environment-state",
            "--no-images",
            "--no-progress",
        ],
        _offline_env(base_env),
    )
    out = root / "train"
    env = hub.client_env(base_env, root / "hf_push")
    proc = _run(
        [
            str(BIN / "lerobot-train"),
            "--policy.type=tcfmp",
            "--dataset.repo_id=local/pusht",
            f"--dataset.root={dataset}",
            "--policy.push_to_hub=true",
            f"--policy.repo_id={REPO_ID}",
            "--policy.device=cpu",
            "--steps=2",
            "--batch_size=4",
            "--save_freq=2",
            "--num_workers=0",
            f"--output_dir={out}",
            compat.disable_tracking_flag(),
            *TINY,
        ],
        env,
        timeout=300,
    )
    checkpoint = out / "checkpoints" / "last" / "pretrained_model"
    assert (checkpoint / "model.safetensors").is_file(), f"no local checkpoint under {out}"
    return SimpleNamespace(root=root, checkpoint=checkpoint, log=proc.stdout + proc.stderr)


# ---- a. push ------------------------------------------------------------------------------------
def test_lerobot_train_pushes_checkpoint_to_hub(hub, pushed):
    assert hub.unhandled == [], f"client called endpoints the fake hub does not serve: {hub.unhandled}"
    remote = hub.files(REPO_ID)
    local = {p.name: p.read_bytes() for p in pushed.checkpoint.iterdir() if p.is_file()}

    expected = {
        "config.json",
        "model.safetensors",
        "train_config.json",
        "README.md",
        "policy_preprocessor.json",
        "policy_postprocessor.json",
    }
    assert expected <= set(remote), f"missing on the hub: {expected - set(remote)}"

    def states(prefix: str) -> list[str]:
        return [f for f in remote if f.startswith(prefix) and f.endswith(".safetensors")]

    pre_states, post_states = states("policy_preprocessor_step_"), states("policy_postprocessor_step_")
    assert pre_states and post_states, f"processor state files not pushed: {sorted(remote)}"

    # Every file of the local checkpoint went up, unchanged (push re-saves the same tensors).
    assert set(local) <= set(remote), f"local files not pushed: {set(local) - set(remote)}"
    for name, data in local.items():
        assert remote[name] == data, f"{name} on the hub differs from the local checkpoint"
    assert remote["model.safetensors"] == (pushed.checkpoint / "model.safetensors").read_bytes()

    config = json.loads(remote["config.json"])
    assert config["type"] == "tcfmp"
    assert config["repo_id"] == REPO_ID
    # The processors' normaliser state holds the dataset stats and is what makes the pull usable.
    stats = load_file(pushed.checkpoint / pre_states[0])
    assert any(k.startswith("action.") for k in stats), sorted(stats)

    # LeRobot's own path was used: policy commit + pre + post processor commits, model card checked.
    commits = [c.message for c in hub.repo(REPO_ID).commits]
    assert compat.hub_model_commit_messages() <= set(commits), commits
    assert len(commits) >= 4, commits  # initial + policy + preprocessor + postprocessor
    assert f"Model pushed to {hub.endpoint}/{REPO_ID}" in pushed.log
    # ModelCard.validate() posts to the hard-coded https://huggingface.co, not to HF_ENDPOINT.
    assert ("POST", "/api/validate-yaml", "huggingface.co") in hub.redirected, hub.redirected


# ---- b. pull ------------------------------------------------------------------------------------
PULL_SCRIPT = textwrap.dedent(
    """
    import sys
    import torch
    import lerobot_tcfmp  # noqa: F401  (registers the policy type)
    from lerobot.policies.factory import make_pre_post_processors
    from lerobot_tcfmp.tcfmp.modeling_tcfmp import TCFMPPolicy

    hub_id, local_dir, out = sys.argv[1:4]

    def rollout(source):
        policy = TCFMPPolicy.from_pretrained(source)
        pre, post = make_pre_post_processors(policy.config, pretrained_path=source)
        policy.reset()
        gen = torch.Generator().manual_seed(123)
        torch.manual_seed(0)
        actions = []
        for _ in range(3):
            obs = {
                "observation.state": torch.rand(2, generator=gen) * 512,
                "observation.environment_state": torch.rand(16, generator=gen) * 512,
                "task": "Push the T-shaped block onto the T-shaped target.",
            }
            actions.append(post(policy.select_action(pre(obs))))
        state = {k: v.detach().cpu().clone() for k, v in policy.state_dict().items()}
        return state, torch.cat(actions)

    hub_state, hub_actions = rollout(hub_id)
    local_state, local_actions = rollout(local_dir)
    torch.save(
        {"hub_state": hub_state, "hub_actions": hub_actions,
         "local_state": local_state, "local_actions": local_actions},
        out,
    )
    """
)


def _pull(env: dict[str, str], local_dir: Path, out: Path) -> dict:
    _run([sys.executable, "-c", PULL_SCRIPT, REPO_ID, str(local_dir), str(out)], env)
    return torch.load(out, weights_only=True)


def _assert_same_policy(result: dict, checkpoint: Path) -> None:
    hub_state, local_state = result["hub_state"], result["local_state"]
    assert set(hub_state) == set(local_state)
    saved = load_file(checkpoint / "model.safetensors")
    for key, value in saved.items():  # every saved tensor arrived intact
        assert torch.equal(hub_state[key], value), key
    for key in local_state:
        assert torch.equal(hub_state[key], local_state[key]), key
    assert result["hub_actions"].shape == (3, 2)
    assert torch.isfinite(result["hub_actions"]).all()
    assert torch.equal(result["hub_actions"], result["local_actions"])


def test_from_pretrained_hub_id_downloads_then_resolves_offline(hub, pushed, tmp_path):
    hf_home = tmp_path / "hf_pull"
    online_env = hub.client_env({**os.environ, "WANDB_MODE": "disabled"}, hf_home)
    cache = Path(online_env["HF_HUB_CACHE"])
    assert not cache.exists() or not any(cache.iterdir())

    n_before = len(hub.requests)
    online = _pull(online_env, pushed.checkpoint, tmp_path / "online.pt")
    downloads = {path for method, path in hub.requests[n_before:] if method == "GET"}
    for name in ("config.json", "model.safetensors", "policy_preprocessor.json", "policy_postprocessor.json"):
        assert f"/{REPO_ID}/resolve/main/{name}" in downloads, sorted(downloads)
    assert hub.unhandled == [], hub.unhandled
    _assert_same_policy(online, pushed.checkpoint)

    # The files sit in the standard cache layout, byte-identical to the local checkpoint.
    repo_cache = cache / f"models--{REPO_ID.replace('/', '--')}"
    head = (repo_cache / "refs" / "main").read_text().strip()
    assert head == hub.repo(REPO_ID).branches["main"]
    snapshot = repo_cache / "snapshots" / head
    for name in ("config.json", "model.safetensors", "policy_preprocessor.json", "policy_postprocessor.json"):
        assert (snapshot / name).read_bytes() == (pushed.checkpoint / name).read_bytes(), name

    # Offline: same hub id, resolved from the cache alone; the (still running) hub sees nothing.
    n_before = len(hub.requests)
    offline = _pull(_offline_env(online_env), pushed.checkpoint, tmp_path / "offline.pt")
    assert hub.requests[n_before:] == [], f"offline load contacted the hub: {hub.requests[n_before:]}"
    _assert_same_policy(offline, pushed.checkpoint)
    assert torch.equal(offline["hub_actions"], online["hub_actions"])


# ---- c. corrupt / missing weights ---------------------------------------------------------------
def _truncated_copy(checkpoint: Path, dest: Path) -> Path:
    shutil.copytree(checkpoint, dest)
    weights = dest / "model.safetensors"
    data = weights.read_bytes()
    weights.write_bytes(data[: len(data) // 2])
    return dest


CORRUPT_HUB_SCRIPT = textwrap.dedent(
    """
    import json, sys
    from huggingface_hub import HfApi
    import lerobot_tcfmp  # noqa: F401
    from lerobot_tcfmp.tcfmp.modeling_tcfmp import TCFMPPolicy

    corrupt_dir, config_only_dir, out = sys.argv[1:4]
    api = HfApi()
    results = {}
    try:  # the truncated checkpoint as a local directory
        TCFMPPolicy.from_pretrained(corrupt_dir)
        results["local_truncated"] = None
    except Exception as exc:
        results["local_truncated"] = {"type": type(exc).__name__, "message": str(exc)}
    # Cache-only resolution of a hub id that was never downloaded (the cache here is empty).
    try:
        TCFMPPolicy.from_pretrained("tester/tcfmp-tiny", local_files_only=True)
        results["not_cached"] = None
    except Exception as exc:
        results["not_cached"] = {"type": type(exc).__name__, "message": str(exc), "cause": str(exc.__cause__)}
    repos = (("tester/tcfmp-corrupt", corrupt_dir), ("tester/tcfmp-no-weights", config_only_dir))
    for repo_id, folder in repos:
        api.create_repo(repo_id, exist_ok=True)
        api.upload_folder(repo_id=repo_id, folder_path=folder)
        try:
            TCFMPPolicy.from_pretrained(repo_id)
            results[repo_id] = None
        except Exception as exc:
            results[repo_id] = {"type": type(exc).__name__, "message": str(exc)}
    json.dump(results, open(out, "w"))
    """
)


@pytest.fixture(scope="module")
def failures(hub, pushed, tmp_path_factory) -> dict:
    """One subprocess (online, empty cache) that makes from_pretrained fail in four ways."""
    tmp = tmp_path_factory.mktemp("failures")
    corrupt = _truncated_copy(pushed.checkpoint, tmp / "corrupt")
    config_only = tmp / "config_only"
    config_only.mkdir()
    shutil.copy(pushed.checkpoint / "config.json", config_only / "config.json")
    out = tmp / "errors.json"
    env = hub.client_env(dict(os.environ), tmp / "hf_corrupt")
    n_before = len(hub.requests)
    _run([sys.executable, "-c", CORRUPT_HUB_SCRIPT, str(corrupt), str(config_only), str(out)], env)
    results = json.loads(out.read_text())
    results["requests"] = hub.requests[n_before:]
    return results


def test_truncated_local_checkpoint_error_names_file(failures):
    local = failures["local_truncated"]
    assert local is not None, "a truncated local model.safetensors loaded without error"
    assert "model.safetensors" in local["message"], local


def test_corrupt_missing_or_uncached_hub_weights_fail_clearly(failures):
    # Not in the cache + cache-only: huggingface_hub's LocalEntryNotFoundError and no request made.
    # (Its message names neither the repo nor the file: "Cannot find the requested files in the disk
    # cache and outgoing traffic has been disabled. ...")
    not_cached = failures["not_cached"]
    assert not_cached is not None, "from_pretrained(local_files_only=True) loaded an uncached hub id"
    assert not_cached["type"] == "LocalEntryNotFoundError", not_cached
    assert not [r for r in failures["requests"] if REPO_ID + "/" in r[1]], failures["requests"]

    truncated = failures["tester/tcfmp-corrupt"]
    assert truncated is not None, "a truncated model.safetensors from the hub loaded without error"
    assert "model.safetensors" in truncated["message"], truncated
    missing = failures["tester/tcfmp-no-weights"]
    assert missing is not None, "a repo without model.safetensors loaded without error"
    assert missing["type"] == "FileNotFoundError", missing
    assert "model.safetensors" in missing["message"], missing
