"""Constants of the bimanual insertion task shared by the env, its robot and scene, its LeRobot config
(`envs/configs.py`) and the demonstration recorder (`data/insertion_demos.py`).

Plain Python (no MuJoCo, no numpy), so the cheap modules can import it. The adapters' dimensions are
in `geometry.py`.
"""

TASK = "BimanualInsertion-v0"  # the gym id's name inside the `lerobot_tcfmp` namespace
ARMS = ("left", "right")  # in this order in actions and states; the left arm holds the +y handle
FRONT_CAMERA = "front"
CAMERAS = (FRONT_CAMERA, *(f"{arm}_wrist" for arm in ARMS))  # the scene's camera and one per wrist

ACTION_DIM_PER_ARM = 9  # 6D delta rotation, delta position
STATE_DIM_PER_ARM = 18  # 6D rotation, position, cube root of the peg error, wrist force, wrist torque
ACTION_DIM = ACTION_DIM_PER_ARM * len(ARMS)  # 18
STATE_DIM = STATE_DIM_PER_ARM * len(ARMS)  # 36

FPS = 50  # control rate
PHYSICS_TIMESTEP = 0.002  # s: 10 physics steps per control step
EPISODE_LENGTH = 300  # control steps (6 s): max_episode_steps of the gym id and the LeRobot config

NOISE_CHOICES = ("none", "low", "high")  # named noise levels, `noise.NOISE_LEVELS`
OBS_TYPES = ("pixels_agent_pos", "state", "pixels", "environment_state_agent_pos")  # the default first
# Observation types without cameras. "environment_state_agent_pos" adds `environment_state`, a copy of
# `agent_pos`, for policies that require an `observation.environment_state` input (LeRobot's diffusion).
STATE_OBS_TYPES = ("state", "environment_state_agent_pos")

IMAGE_SIZE = 96  # default width and height of the camera images (px)
VISUALIZATION_WIDTH, VISUALIZATION_HEIGHT = 320, 240  # default size of `render()` frames (px)
