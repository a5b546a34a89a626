"""`lerobot_tcfmp.envs`: importing the package registers the gym ids without loading MuJoCo."""

import os
import subprocess
import sys


def test_package_import_does_not_load_mujoco():
    code = (
        "import sys, gymnasium as gym, lerobot_tcfmp.envs; "
        "assert 'mujoco' not in sys.modules, 'mujoco imported'; "
        "assert 'lerobot_tcfmp/BimanualInsertion-v0' in gym.registry"
    )
    subprocess.run([sys.executable, "-c", code], check=True, env=dict(os.environ, HF_HUB_OFFLINE="1"))
