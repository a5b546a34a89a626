"""LeRobot `EnvConfig`s of this package's tasks: `--env.type=bimanual_insertion` and `--env.type=pusht_goal`.

Cheap to import (no MuJoCo, no gym-pusht): `lerobot-eval` builds the env through
`gym.make("lerobot_tcfmp/<task>", **gym_kwargs)`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.configs import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_IMAGE, OBS_IMAGES, OBS_STATE

from lerobot_tcfmp.compat import gym_sim_settings
from lerobot_tcfmp.envs.bimanual_insertion.constants import (
    ACTION_DIM,
    CAMERAS,
    EPISODE_LENGTH,
    FPS,
    IMAGE_SIZE,
    NOISE_CHOICES,
    OBS_TYPES,
    STATE_DIM,
    STATE_OBS_TYPES,
    TASK,
    VISUALIZATION_HEIGHT,
    VISUALIZATION_WIDTH,
)
from lerobot_tcfmp.envs.bimanual_insertion.prompts import resolve_instruction
from lerobot_tcfmp.envs.pusht_goal.goals import CENTRE, goal_instruction, resolve_goal


def check_common_fields(cfg: EnvConfig, *, obs_types: tuple[str, ...], fps: int, fps_reason: str) -> None:
    """Raise ValueError naming the field for an `obs_type`, `fps`, `episode_length` or image size out of range."""
    if cfg.obs_type not in obs_types:
        raise ValueError(f"env.obs_type must be one of {obs_types}, got {cfg.obs_type!r}")
    if cfg.fps != fps:
        raise ValueError(f"env.fps is fixed by {fps_reason} at {fps}, got {cfg.fps}")
    if cfg.episode_length < 1:
        raise ValueError(f"env.episode_length must be >= 1, got {cfg.episode_length}")
    for name in ("observation_width", "observation_height", "visualization_width", "visualization_height"):
        if getattr(cfg, name) < 8:
            raise ValueError(f"env.{name} must be >= 8, got {getattr(cfg, name)}")


@EnvConfig.register_subclass("bimanual_insertion")
@dataclass
class BimanualInsertionEnvConfig(EnvConfig):
    """Bimanual quad-peg insertion (see docs/bimanual_insertion.md).

    Args:
        task: gym id inside the `lerobot_tcfmp` namespace.
        fps: control rate; fixed by the simulation (50 Hz).
        episode_length: `max_episode_steps` of the gym env.
        noise: "none", "low" or "high" action and observation noise.
        obs_type: "pixels_agent_pos", "state", "pixels" or "environment_state_agent_pos" (the state,
            plus a copy of it as `observation.environment_state` for LeRobot's diffusion policy, which
            refuses a state-only input).
        cameras: observed cameras among "front", "left_wrist", "right_wrist".
        observation_width, observation_height: camera image size.
        visualization_width, visualization_height: size of the frames of eval videos.
        instruction: "P1".."P4" (the TC-FMP paper's prompts) or any instruction string.
    """

    task: str | None = TASK
    fps: int = FPS
    episode_length: int = EPISODE_LENGTH
    noise: str = "none"
    obs_type: str = "pixels_agent_pos"
    cameras: list[str] = field(default_factory=lambda: list(CAMERAS))
    observation_width: int = IMAGE_SIZE
    observation_height: int = IMAGE_SIZE
    visualization_width: int = VISUALIZATION_WIDTH
    visualization_height: int = VISUALIZATION_HEIGHT
    render_mode: str = "rgb_array"
    instruction: str = "P1"
    features: dict[str, PolicyFeature] = field(
        default_factory=lambda: {ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(ACTION_DIM,))}
    )
    features_map: dict[str, str] = field(default_factory=lambda: {ACTION: ACTION, "agent_pos": OBS_STATE})

    def __post_init__(self):
        if self.noise not in NOISE_CHOICES:
            raise ValueError(f"env.noise must be one of {NOISE_CHOICES}, got {self.noise!r}")
        check_common_fields(self, obs_types=OBS_TYPES, fps=FPS, fps_reason="the simulation")
        bad = [c for c in self.cameras if c not in CAMERAS]
        if bad:
            raise ValueError(f"env.cameras must be among {CAMERAS}, got unknown {bad}")
        if self.obs_type not in STATE_OBS_TYPES and not self.cameras:
            raise ValueError(f"env.obs_type={self.obs_type!r} needs at least one camera in env.cameras")
        resolve_instruction(self.instruction)  # raises on an empty instruction
        if self.obs_type != "pixels":
            self.features["agent_pos"] = PolicyFeature(type=FeatureType.STATE, shape=(STATE_DIM,))
        if self.obs_type == "environment_state_agent_pos":
            self.features["environment_state"] = PolicyFeature(type=FeatureType.ENV, shape=(STATE_DIM,))
            self.features_map["environment_state"] = OBS_ENV_STATE
        if self.obs_type not in STATE_OBS_TYPES:
            for cam in self.cameras:
                self.features[f"pixels/{cam}"] = PolicyFeature(
                    type=FeatureType.VISUAL, shape=(self.observation_height, self.observation_width, 3)
                )
                self.features_map[f"pixels/{cam}"] = f"{OBS_IMAGES}.{cam}"

    @property
    def package_name(self) -> str:
        return "lerobot_tcfmp"

    @property
    def task_description(self) -> str:
        return resolve_instruction(self.instruction)

    @property
    def gym_kwargs(self) -> dict:
        return {
            "obs_type": self.obs_type,
            "cameras": tuple(self.cameras) if self.obs_type not in STATE_OBS_TYPES else (),
            "observation_width": self.observation_width,
            "observation_height": self.observation_height,
            "visualization_width": self.visualization_width,
            "visualization_height": self.visualization_height,
            "render_mode": self.render_mode,
            "noise": self.noise,
            "instruction": self.task_description,
            "max_episode_steps": self.episode_length,
        }

    def sim_settings(self) -> dict:
        """LeRobot 0.7's env description (0.6.1 never calls it): actions are per-step pose changes."""
        return gym_sim_settings(self, control_mode="delta", instruction=self.task_description)


PUSHT_OBS_TYPE_CHOICES = ("pixels_agent_pos", "environment_state_agent_pos")


@EnvConfig.register_subclass("pusht_goal")
@dataclass
class PushTGoalEnvConfig(EnvConfig):
    """gym-pusht's PushT with a configurable goal (`lerobot_tcfmp/PushTGoal-v0`, see envs/pusht_goal).

    LeRobot's own `pusht` config with two more fields; observation images default to 96 x 96, the
    size of the demonstrations (and gym-pusht's own default), and are passed to the env.

    Args:
        goal: "centre" (gym-pusht's (256, 256, pi/4)), "lower_right" (356, 356, pi/4) or a pose
            "x,y,theta" (pixels, pixels, radians).
        instruction: the env's `task_description`, which lerobot-eval gives the policy as its task;
            default (None) the named goal's training instruction. "" = no instruction (null condition).
        obs_type: "pixels_agent_pos" or "environment_state_agent_pos" (the 16 block keypoints).
    """

    task: str | None = "PushTGoal-v0"
    fps: int = 10
    episode_length: int = 300
    goal: str = CENTRE
    instruction: str | None = None
    obs_type: str = "pixels_agent_pos"
    render_mode: str = "rgb_array"
    observation_width: int = 96
    observation_height: int = 96
    visualization_width: int = 384
    visualization_height: int = 384
    features: dict[str, PolicyFeature] = field(
        default_factory=lambda: {
            ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(2,)),
            "agent_pos": PolicyFeature(type=FeatureType.STATE, shape=(2,)),
        }
    )
    features_map: dict[str, str] = field(
        default_factory=lambda: {
            ACTION: ACTION,
            "agent_pos": OBS_STATE,
            "environment_state": OBS_ENV_STATE,
            "pixels": OBS_IMAGE,
        }
    )

    def __post_init__(self):
        try:
            resolve_goal(self.goal)
        except ValueError as err:
            raise ValueError(f"env.goal: {err}") from None
        check_common_fields(self, obs_types=PUSHT_OBS_TYPE_CHOICES, fps=10, fps_reason="gym-pusht's control rate")
        if self.obs_type == "pixels_agent_pos":
            self.features["pixels"] = PolicyFeature(
                type=FeatureType.VISUAL, shape=(self.observation_height, self.observation_width, 3)
            )
        else:
            self.features["environment_state"] = PolicyFeature(type=FeatureType.ENV, shape=(16,))

    @property
    def package_name(self) -> str:
        return "lerobot_tcfmp"

    @property
    def task_description(self) -> str:
        if self.instruction is not None:
            return self.instruction
        return goal_instruction(resolve_goal(self.goal)[0])

    @property
    def gym_kwargs(self) -> dict:
        return {
            "goal": self.goal,
            "instruction": self.task_description,
            "obs_type": self.obs_type,
            "render_mode": self.render_mode,
            "observation_width": self.observation_width,
            "observation_height": self.observation_height,
            "visualization_width": self.visualization_width,
            "visualization_height": self.visualization_height,
            "max_episode_steps": self.episode_length,
        }

    def sim_settings(self) -> dict:
        """LeRobot 0.7's env description (0.6.1 never calls it): actions are target positions of the agent,
        as for LeRobot's own `pusht`."""
        return gym_sim_settings(self, control_mode="position", instruction=self.task_description)
