"""LeRobot 0.7's remote inference on loopback: `lerobot-policy-server` serves a TC-FMP checkpoint and
`lerobot-rollout --inference.type=remote` drives the sim robot with it, in chunk and RTC mode, the instruction
from `--task`; a client with no server fails within its handshake timeout, naming the fix."""

import json
import socket
import subprocess
import time
from pathlib import Path

import pytest
from benchmark_helpers import SIM_PUSHT_ROLLOUT, bench_env

from lerobot_tcfmp import compat

from policy_helpers import tiny_image_checkpoint

pytestmark = pytest.mark.skipif(not compat.CHUNK_INFERENCE, reason="lerobot-policy-server is LeRobot 0.7's")

SEMANTICS = "pusht-position-v1"  # LeRobot's PushT descriptor (agent.x, agent.y)
DEPLOYMENT = "tcfmp_pusht"
TASK = "Push the T-shaped block onto the T-shaped target."


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def server_config(checkpoint: Path, endpoint: str) -> dict:
    """The server's config for PushT's sim robot: its two features, exactly as the robot describes them."""
    state_names = ["agent.x", "agent.y"]
    image = {"name": "observation.image", "shape": [96, 96, 3], "dtype": "uint8", "kind": "rgb"}
    state = {"name": "observation.state", "shape": [2], "dtype": "float32", "names": state_names}
    action = {"name": "action", "shape": [2], "dtype": "float32", "names": state_names}
    return {
        "deployment": DEPLOYMENT,
        "model": {"repo_or_path": str(checkpoint), "device": "cpu"},
        "execution": {
            "supported_modes": ["chunk", "rtc_guided"],
            "action_fps": 10.0,
            "warmup_calls": 1,
            "rtc": {"execution_horizon": 8},
        },
        "zenoh": {"listen_endpoints": [endpoint]},
        "semantics": SEMANTICS,
        "features": [{**image, "semantics": SEMANTICS}, {**state, "semantics": SEMANTICS}],
        "action_feature": {**action, "semantics": SEMANTICS},
    }


def remote_rollout(endpoint: str, *flags: str, timeout: int = 120) -> subprocess.CompletedProcess:
    cmd = [
        *SIM_PUSHT_ROLLOUT,
        "--inference.type=remote",
        f"--inference.endpoint={endpoint}",
        f"--inference.deployment={DEPLOYMENT}",
        f"--inference.semantics={SEMANTICS}",
        '--rename_map={"observation.images.image": "observation.image"}',
        "--duration=3",
        *flags,
    ]
    return subprocess.run(cmd, env=bench_env(), capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    """A running server on a free loopback port; its endpoint. Stopped (SIGTERM, then kill) at the end."""
    root = tmp_path_factory.mktemp("policy_server")
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    config = root / "serve.json"
    config.write_text(json.dumps(server_config(tiny_image_checkpoint(root / "ckpt", n_obs_steps=1), endpoint)))
    log = root / "server.log"
    with log.open("w") as out:
        proc = subprocess.Popen(
            ["lerobot-policy-server", f"--config_path={config}"], env=bench_env(), stdout=out, stderr=subprocess.STDOUT
        )
    deadline = time.monotonic() + 240
    while "Policy server ready" not in log.read_text():
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"the policy server did not become ready (rc {proc.poll()}):\n{log.read_text()[-4000:]}")
        time.sleep(0.5)
    yield endpoint
    proc.terminate()
    try:
        proc.wait(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()


@pytest.mark.parametrize("mode", ["chunk", "rtc_guided"])
def test_remote_rollout_on_loopback(server, mode):
    proc = remote_rollout(server, f"--task={TASK}", f"--inference.mode={mode}", "--inference.handshake_timeout_s=20")
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0, log[-4000:]
    assert "Rollout finished" in log and f"mode={mode}" in log, log[-4000:]


def test_no_server_fails_within_the_handshake_timeout_naming_the_fix():
    start = time.monotonic()
    proc = remote_rollout(f"tcp/127.0.0.1:{_free_port()}", f"--task={TASK}", "--inference.handshake_timeout_s=3")
    assert proc.returncode != 0 and time.monotonic() - start < 90
    assert "Check that the server/router is running" in proc.stderr, proc.stderr[-3000:]
