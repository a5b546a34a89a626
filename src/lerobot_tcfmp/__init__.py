"""TC-FMP: a text-conditioned flow-matching visuomotor policy, as a LeRobot plugin (LeRobot 0.6.1 and
0.7.x; the differences between them live in `lerobot_tcfmp.compat`).

Importing this package registers with LeRobot the `tcfmp` policy config (`lerobot_tcfmp.tcfmp`), `sfp`,
the Streaming Flow Policy baseline (`lerobot_tcfmp.sfp`), and their optimiser preset `tcfmp_adamw`
(`lerobot_tcfmp.optim`); and with gymnasium and LeRobot the bimanual insertion task (gym id
`lerobot_tcfmp/BimanualInsertion-v0`, LeRobot env type `bimanual_insertion`) and the two-goal PushT (gym
id `lerobot_tcfmp/PushTGoal-v0`, LeRobot env type `pusht_goal`). Heavy dependencies
(sentence-transformers, mujoco, gym-pusht) load lazily.
"""

from lerobot_tcfmp import envs  # noqa: F401  (registers the gym env and its EnvConfig)
from lerobot_tcfmp.sfp.configuration_sfp import SFPConfig
from lerobot_tcfmp.tcfmp.configuration_tcfmp import TCFMPConfig

__all__ = ["SFPConfig", "TCFMPConfig"]
__version__ = "0.1.0"
