"""Where a benchmark result was made: the checkout, the machine and the git commit, recorded in every
result file."""

from __future__ import annotations

import os
import platform
import socket
import subprocess
from pathlib import Path

# The source checkout (src layout: src/lerobot_tcfmp/benchmarking/ -> the repository root), whose configs/,
# examples/ and benchmarks/results/ the benchmark scripts use.
REPO_ROOT = Path(__file__).resolve().parents[3]


# The installed versions recorded with every result: the libraries whose changes can move a number (the
# simulators' physics, LeRobot's normalisers and eval loop, torch's kernels).
RECORDED_PACKAGES = ("lerobot", "torch", "mujoco", "gymnasium", "gym-pusht", "pymunk", "numpy")


def package_versions(names: tuple[str, ...] = RECORDED_PACKAGES) -> dict[str, str | None]:
    """Installed version of each distribution in `names` (None where it is not installed)."""
    from importlib import metadata

    versions: dict[str, str | None] = {}
    for name in names:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return versions


def machine_info(device: str) -> dict:
    """Host, CPU model and cores (visible and usable), torch and Python versions, the recorded packages'
    versions, device (and its GPU)."""
    import torch

    cpu = platform.processor() or ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    info = {
        "hostname": socket.gethostname(),
        "cpu_model": cpu,
        "cpu_cores": os.cpu_count(),
        "torch": torch.__version__,
        "python": platform.python_version(),
        "packages": package_versions(),
        "device": device,
    }
    if hasattr(os, "sched_getaffinity"):
        info["cpu_cores_usable"] = len(os.sched_getaffinity(0))
    if device.startswith("cuda") and torch.cuda.is_available():
        info["gpu"] = torch.cuda.get_device_name(0)
    return info


def git_info() -> dict:
    """The checkout's commit and whether tracked files differ from it (None where git cannot tell)."""

    def _git(*args: str) -> str | None:
        try:
            out = subprocess.run(["git", *args], cwd=REPO_ROOT, capture_output=True, text=True, check=True)
        except (OSError, subprocess.CalledProcessError):
            return None
        return out.stdout.strip()

    commit = _git("rev-parse", "HEAD")
    status = _git("status", "--porcelain", "--untracked-files=no")
    return {"commit": commit, "dirty": None if status is None else bool(status)}
