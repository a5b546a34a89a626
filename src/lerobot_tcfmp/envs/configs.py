"""LeRobot `EnvConfig` of the bimanual insertion task: `--env.type=bimanual_insertion`.

Cheap to import (no MuJoCo): `lerobot-eval` builds the env through
`gym.make("lerobot_tcfmp/BimanualInsertion-v0", **gym_kwargs)`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.configs import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_IMAGES, OBS_STATE

from lerobot_tcfmp.envs.bimanual_insertion.prompts import resolve_instruction

ACTION_DIM = 18
STATE_DIM = 36
CAMERAS = ("front", "left_wrist", "right_wrist")
NOISE_CHOICES = ("none", "low", "high")
OBS_TYPE_CHOICES = ("pixels_agent_pos", "state", "pixels", "environment_state_agent_pos")
STATE_OBS_TYPES = ("state", "environment_state_agent_pos")  # no cameras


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

    task: str | None = "BimanualInsertion-v0"
    fps: int = 50
    episode_length: int = 300
    noise: str = "none"
    obs_type: str = "pixels_agent_pos"
    cameras: list[str] = field(default_factory=lambda: list(CAMERAS))
    observation_width: int = 96
    observation_height: int = 96
    visualization_width: int = 320
    visualization_height: int = 240
    render_mode: str = "rgb_array"
    instruction: str = "P1"
    features: dict[str, PolicyFeature] = field(
        default_factory=lambda: {ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(ACTION_DIM,))}
    )
    features_map: dict[str, str] = field(default_factory=lambda: {ACTION: ACTION, "agent_pos": OBS_STATE})

    def __post_init__(self):
        if self.noise not in NOISE_CHOICES:
            raise ValueError(f"env.noise must be one of {NOISE_CHOICES}, got {self.noise!r}")
        if self.obs_type not in OBS_TYPE_CHOICES:
            raise ValueError(f"env.obs_type must be one of {OBS_TYPE_CHOICES}, got {self.obs_type!r}")
        if self.fps != 50:
            raise ValueError(f"env.fps is fixed by the simulation at 50, got {self.fps}")
        if self.episode_length < 1:
            raise ValueError(f"env.episode_length must be >= 1, got {self.episode_length}")
        for name in (
            "observation_width",
            "observation_height",
            "visualization_width",
            "visualization_height",
        ):
            if getattr(self, name) < 8:
                raise ValueError(f"env.{name} must be >= 8, got {getattr(self, name)}")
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
