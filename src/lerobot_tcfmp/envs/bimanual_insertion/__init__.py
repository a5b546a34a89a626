"""Bimanual quad-peg insertion (the TC-FMP paper's task), simulated in MuJoCo.

Importing this package is cheap: MuJoCo is imported only by the modules that need it
(`rotations`, and so `noise`, `task`, `robot`, `scene`, `env`, `expert`); `constants`, `geometry`,
`mjcf` and `prompts` do without it. The gym id `lerobot_tcfmp/BimanualInsertion-v0` is registered
by `lerobot_tcfmp.envs`, which also sets `MUJOCO_GL` before any of them imports MuJoCo.
"""

from lerobot_tcfmp.envs.bimanual_insertion.prompts import P1, P2, P3, P4, PROMPTS

__all__ = ["P1", "P2", "P3", "P4", "PROMPTS"]
