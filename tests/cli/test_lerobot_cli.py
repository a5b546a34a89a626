"""lerobot-train and lerobot-eval end to end on a tiny converted PushT subset, CPU, offline, no discovery flag."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from lerobot_tcfmp import compat

pytestmark = pytest.mark.lerobot_cli  # also run under LeRobot 0.6.1 in CI

REPO = Path(__file__).resolve().parents[2]
UNRELATED = "Bake a chocolate cake."

TINY = [
    "--policy.down_dims=[32,64]",
    "--policy.n_groups=8",
    "--policy.time_embed_dim=32",
    "--policy.num_inference_steps=2",
]
POLICY_FLAGS = {
    "tcfmp": ["--policy.type=tcfmp", "--policy.instruction=Push the T-shaped gray block to goal zone in green.", *TINY],
    "sfp": ["--policy.type=sfp", "--policy.hidden_dims=[32,32]", "--policy.time_embed_dim=16"],
}


def _env() -> dict:
    env = dict(os.environ, HF_HUB_OFFLINE="1", HF_DATASETS_OFFLINE="1", WANDB_MODE="disabled")
    env.pop("PYTHONPATH", None)  # prove discovery works from the installed distribution alone
    return env


def _run(cmd: list[str], cwd: Path) -> subprocess.CompletedProcess:
    proc = subprocess.run(cmd, cwd=cwd, env=_env(), capture_output=True, text=True, timeout=900)
    if proc.returncode != 0:
        raise AssertionError(f"{' '.join(cmd)} failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-6000:]}")
    return proc


def _bin(name: str) -> str:
    return str(Path(sys.executable).parent / name)


STATE = ("state", 20, ["--no-images", "--environment-state"], "environment_state_agent_pos", [])
IMAGE = ("image", 3, [], "pixels_agent_pos", ["--policy.crop_shape=[84,84]"])


@pytest.mark.parametrize(
    "policy,mode,train_steps,convert_flags,obs_type,extra",
    [("tcfmp", *STATE), ("tcfmp", *IMAGE), ("sfp", *STATE)],
)
def test_train_then_eval_pusht(tmp_path, policy, mode, train_steps, convert_flags, obs_type, extra):
    data = tmp_path / "data"
    _run(
        [_bin("tcfmp-convert-pusht"), "--root", str(data), "--episodes", "5", "--no-progress", *convert_flags], tmp_path
    )
    train_dir = tmp_path / "train"
    _run(
        [
            _bin("lerobot-train"),
            "--dataset.repo_id=local/pusht",
            f"--dataset.root={data}",
            "--dataset.video_backend=pyav",
            "--policy.push_to_hub=false",
            "--policy.device=cpu",
            f"--steps={train_steps}",
            "--batch_size=8",
            f"--save_freq={train_steps}",
            "--log_freq=10",
            "--num_workers=0",
            f"--output_dir={train_dir}",
            compat.disable_tracking_flag(),
            *POLICY_FLAGS[policy],
            *extra,
        ],
        tmp_path,
    )
    ckpt = train_dir / "checkpoints" / "last" / "pretrained_model"
    assert (ckpt / "model.safetensors").is_file() and (ckpt / "config.json").is_file()
    assert json.loads((ckpt / "config.json").read_text())["type"] == policy

    eval_dir = tmp_path / "eval"
    _run(
        [
            _bin("lerobot-eval"),
            f"--policy.path={ckpt}",
            "--env.type=pusht",
            *compat.pusht_eval_flags(obs_type, n_episodes=2, batch_size=2),
            "--eval.n_episodes=2",
            "--policy.device=cpu",
            f"--output_dir={eval_dir}",
        ],
        tmp_path,
    )
    info = json.loads((eval_dir / "eval_info.json").read_text())
    overall = info["overall"]
    assert overall["n_episodes"] == 2
    assert 0.0 <= overall["avg_max_reward"] <= 1.0 and 0.0 <= overall["pc_success"] <= 100.0


def _tiny_train(tmp_path: Path, name: str, *extra: str, save_freq: int = 6) -> Path:
    """tcfmp-train for 6 steps on a 3-episode state-mode conversion (made once per tmp_path)."""
    data = tmp_path / "data"
    if not data.exists():
        _run(
            [
                _bin("tcfmp-convert-pusht"),
                "--root",
                str(data),
                "--episodes",
                "3",
                "--no-progress",
                "--no-images",
                "--environment-state",
            ],
            tmp_path,
        )
    out = tmp_path / name
    _run(
        [
            _bin("tcfmp-train"),
            "--config_path=configs/pusht_state_cpu.json",
            f"--dataset.root={data}",
            f"--output_dir={out}",
            "--steps=6",
            f"--save_freq={save_freq}",
            "--log_freq=3",
            "--batch_size=8",
            "--seed=3",
            *TINY,
            *extra,
        ],
        Path(__file__).resolve().parents[2],
    )
    return out


def test_tcfmp_train_writes_a_lerobot_checkpoint(tmp_path):
    out = _tiny_train(tmp_path, "train", save_freq=3)
    for step in ("000003", "000006"):
        pm = out / "checkpoints" / step / "pretrained_model"
        assert (pm / "model.safetensors").is_file() and (pm / "train_config.json").is_file()
        assert (out / "checkpoints" / step / "training_state" / "optimizer_state.safetensors").is_file()
    assert (out / "checkpoints" / "last").resolve().name == "000006"
    cfg = json.loads((out / "checkpoints" / "last" / "pretrained_model" / "config.json").read_text())
    assert cfg["type"] == "tcfmp" and cfg["down_dims"] == [32, 64]


def test_tcfmp_train_held_out_loss_leaves_training_unchanged(tmp_path):
    """--dataset.eval_split/--eval_steps (LeRobot's flags) log a train/held-out loss curve; the
    evaluation uses its own fixed noise, so the trained weights equal those of a run without it."""
    from safetensors.torch import load_file

    with_eval = _tiny_train(tmp_path, "with_eval", "--dataset.eval_split=0.3", "--eval_steps=3")
    without = _tiny_train(tmp_path, "without", "--dataset.eval_split=0.3")
    curve = json.loads((with_eval / "loss_curve.json").read_text())
    assert (curve["train_episodes"], curve["eval_episodes"]) == (2, 1)
    assert [p["step"] for p in curve["points"]] == [3, 6]
    assert all(p["train_loss"] > 0 and p["eval_loss"] > 0 for p in curve["points"])
    assert not (without / "loss_curve.json").exists()
    a = load_file(with_eval / "checkpoints/last/pretrained_model/model.safetensors")
    b = load_file(without / "checkpoints/last/pretrained_model/model.safetensors")
    assert a.keys() == b.keys() and all(a[k].equal(b[k]) for k in a)


def test_tcfmp_train_resumes_a_stopped_run_to_the_same_weights(tmp_path):
    """A run stopped after its step-3 checkpoint (the later one removed, `last` pointing at 3) and continued with
    lerobot-train's `--resume=true` ends with the weights (EMA included) and held-out loss curve of the run that
    never stopped: optimiser, scheduler, RNG and data order are restored."""
    from safetensors.torch import load_file

    flags = ("--dataset.eval_split=0.3", "--eval_steps=3", "--policy.use_ema=true")
    full = _tiny_train(tmp_path, "full", *flags, save_freq=3)
    stopped = tmp_path / "stopped"
    shutil.copytree(full, stopped, symlinks=True)
    shutil.rmtree(stopped / "checkpoints" / "000006")
    (stopped / "checkpoints" / "last").unlink()
    (stopped / "checkpoints" / "last").symlink_to("000003")
    config = stopped / "checkpoints/last/pretrained_model/train_config.json"
    # no --output_dir: the run continues in the checkpoint's own folder (its config names the copied-from one)
    untouched = (full / "checkpoints/000006/pretrained_model/model.safetensors").stat().st_mtime_ns
    proc = _run([_bin("tcfmp-train"), f"--config_path={config}", "--resume=true"], tmp_path)
    assert "resuming" in proc.stderr and "after step 3 of 6" in proc.stderr, proc.stderr[-3000:]
    assert (full / "checkpoints/000006/pretrained_model/model.safetensors").stat().st_mtime_ns == untouched
    assert (stopped / "checkpoints" / "last").resolve().name == "000006"
    a = load_file(full / "checkpoints/last/pretrained_model/model.safetensors")
    b = load_file(stopped / "checkpoints/last/pretrained_model/model.safetensors")
    assert any(k.startswith("ema.") for k in a)
    assert a.keys() == b.keys() and all(a[k].equal(b[k]) for k in a)
    curve = json.loads((full / "loss_curve.json").read_text())
    assert json.loads((stopped / "loss_curve.json").read_text()) == curve and len(curve["points"]) == 2
    # a checkpoint folder without its training state cannot be resumed: the message names the fix
    shutil.rmtree(stopped / "checkpoints" / "000006" / "training_state")
    proc = subprocess.run(
        [_bin("tcfmp-train"), f"--config_path={config}", "--resume=true", "--steps=9"],
        cwd=tmp_path, env=_env(), capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert proc.returncode != 0 and "cannot be resumed" in proc.stderr and "--policy.path=" in proc.stderr
    # nor a finished run without more --steps
    proc = subprocess.run(
        [_bin("tcfmp-train"), f"--config_path={full / 'checkpoints/last/pretrained_model/train_config.json'}",
         "--resume=true"],
        cwd=tmp_path, env=_env(), capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert proc.returncode != 0 and "nothing to resume" in proc.stderr and "a larger --steps" in proc.stderr


def _run_main_job(tmp_path, **job_env):
    """`bash examples/pusht_main.sh` into tmp_path/main with `job_env` (STEPS, EPISODES, ...); asserts it succeeded.
    Returns the process and its result lines ("TC-FMP on PushT ...")."""
    repo = Path(__file__).resolve().parents[2]
    env = dict(
        _env(),
        OUT=str(tmp_path / "main"),
        VIRTUAL_ENV=os.environ.get("VIRTUAL_ENV", str(Path(sys.executable).parents[1])),
        PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}",
        **job_env,
    )
    proc = subprocess.run(
        ["bash", "examples/pusht_main.sh"], cwd=repo, env=env, capture_output=True, text=True, timeout=900
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    return proc, [x for x in proc.stdout.splitlines() if x.startswith("TC-FMP on PushT")]


def test_main_job_tiny_budget(tmp_path):
    """The README's main job with its default config, at a smoke-test budget: it prints its result line."""
    repo = Path(__file__).resolve().parents[2]
    proc, line = _run_main_job(tmp_path, STEPS="4", EPISODES="2", DEMOS="3")
    assert line and "(2 episodes)" in line[0] and "main job wall time" in line[0], proc.stdout[-2000:]
    # No alarming traceback that is not an error (torchcodec's load failure without FFmpeg's libraries:
    # .ci/apt-packages.txt installs them).
    assert "Traceback" not in proc.stdout + proc.stderr, (proc.stdout + proc.stderr)[:4000]
    # Nor the noise a new user saw: LeRobot 0.7's warning about the config's tracker section, and `datasets`'
    # "Cannot enable progress bars" (HF_DATASETS_DISABLE_PROGRESS_BARS against LeRobot's SuppressProgressBars).
    for noise in ("legacy `wandb` section", "Cannot enable progress bars"):
        assert noise not in proc.stdout + proc.stderr, (proc.stdout + proc.stderr)[:4000]
    cfg = json.loads((tmp_path / "main/train/checkpoints/last/pretrained_model/config.json").read_text())
    default = json.loads((repo / "configs/pusht_state_cpu.json").read_text())["policy"]
    assert (cfg["solver"], cfg["num_inference_steps"], cfg["optimizer_lr"]) == (
        default["solver"],
        default["num_inference_steps"],
        default["optimizer_lr"],
    )
    assert (tmp_path / "main/data/meta/info.json").is_file() and not (tmp_path / "main/data.partial").exists()


def test_image_main_job_tiny_budget(tmp_path):
    """`MODE=image bash examples/pusht_main.sh` at a smoke-test budget: the CPU image recipe converts images,
    trains, evaluates in gym-pusht's pixels, and prints its result line."""
    repo = Path(__file__).resolve().parents[2]
    proc, line = _run_main_job(tmp_path, MODE="image", STEPS="2", EPISODES="1", DEMOS="2")
    assert line and "(1 episodes)" in line[0], proc.stdout[-2000:]
    cfg = json.loads((tmp_path / "main/train/checkpoints/last/pretrained_model/config.json").read_text())
    recipe = json.loads((repo / "configs/pusht_image_cpu.json").read_text())["policy"]
    assert cfg["vision_backbone_width"] == recipe["vision_backbone_width"]
    # the recipe supervises the encoder with the block's keypoints: converted, a target, never an input
    assert recipe["env_state_supervision_weight"] > 0
    assert "observation.image" in cfg["input_features"] and "observation.environment_state" not in cfg["input_features"]
    assert cfg["supervision_features"]["observation.environment_state"]["shape"] == [16]


def test_image_main_job_without_the_keypoint_target(tmp_path):
    """`TRAIN_FLAGS=--policy.env_state_supervision_weight=0` (the paper's encoder, unsupervised): the job converts
    images without the keypoints, and the policy has neither them as an input nor a target."""
    proc, line = _run_main_job(
        tmp_path,
        MODE="image",
        STEPS="2",
        EPISODES="1",
        DEMOS="2",
        TRAIN_FLAGS="--policy.env_state_supervision_weight=0",
    )
    assert line and "(1 episodes)" in line[0], proc.stdout[-2000:]
    info = json.loads((tmp_path / "main/data/meta/info.json").read_text())
    assert "observation.environment_state" not in info["features"] and "observation.image" in info["features"]
    cfg = json.loads((tmp_path / "main/train/checkpoints/last/pretrained_model/config.json").read_text())
    assert "observation.environment_state" not in cfg["input_features"] and not cfg["supervision_features"]


def test_distill_a_tiny_main_job_into_one_pass(tmp_path):
    """`tcfmp-distill` on the main job's checkpoint (tiny budget): a 1-step unguided student, a normal tcfmp
    checkpoint that records how it samples and lerobot-eval runs; bad input names the fix."""
    _run_main_job(tmp_path, STEPS="2", EPISODES="1", DEMOS="2")
    teacher = tmp_path / "main/train/checkpoints/last/pretrained_model"
    student_dir = tmp_path / "student"
    cmd = [
        _bin("tcfmp-distill"),
        f"--teacher={teacher}",
        f"--output_dir={student_dir}",
        "--steps=3",
        "--log_freq=1",
        "--policy.distill_teacher_steps=2",
        "--policy.distill_teacher_time_grid=jump:0.9",
    ]
    proc = _run(cmd, tmp_path)
    assert "(euler-2, w = 5, time grid jump:0.9) into 1 unguided step(s)" in proc.stderr, proc.stderr[-3000:]
    assert "ETA" in proc.stderr
    student = student_dir / "checkpoints/last/pretrained_model"
    cfg = json.loads((student / "config.json").read_text())
    assert (cfg["num_inference_steps"], cfg["guidance_scale"], cfg["distill_teacher"]) == (
        1,
        1.0,
        str(teacher.resolve()),
    )
    assert cfg["distill_teacher_steps"] == 2 and cfg["distill_teacher_time_grid"] == "jump:0.9"
    flags = compat.pusht_eval_flags("environment_state_agent_pos", 1, 1)
    _run(
        [
            _bin("lerobot-eval"),
            f"--policy.path={student}",
            "--env.type=pusht",
            *flags,
            "--eval.n_episodes=1",
            "--policy.device=cpu",
            f"--output_dir={tmp_path / 'eval'}",
        ],
        tmp_path,
    )
    assert json.loads((tmp_path / "eval/eval_info.json").read_text())["overall"]["n_episodes"] == 1
    # checkpoints every quarter of the steps (here every step); a run stopped after step 1 and continued with
    # --resume=true ends with the student of the run that never stopped (the teacher is loaded before the RNG
    # state is restored)
    from safetensors.torch import load_file

    stopped = tmp_path / "student_stopped"
    shutil.copytree(student_dir, stopped, symlinks=True)
    for step in ("000002", "000003"):
        shutil.rmtree(stopped / "checkpoints" / step)
    (stopped / "checkpoints" / "last").unlink()
    (stopped / "checkpoints" / "last").symlink_to("000001")
    proc = _run([_bin("tcfmp-distill"), f"--output_dir={stopped}", "--resume=true"], tmp_path)
    assert "after step 1 of 3" in proc.stderr and "Distilling" in proc.stderr, proc.stderr[-3000:]
    a = load_file(student / "model.safetensors")
    b = load_file(stopped / "checkpoints/last/pretrained_model/model.safetensors")
    assert a.keys() == b.keys() and all(a[k].equal(b[k]) for k in a)
    for bad, message in (
        ([f"--teacher={tmp_path}", f"--output_dir={tmp_path / 'x'}"], "holds no config.json"),
        ([f"--teacher={teacher}", f"--output_dir={student_dir}"], "exists: continue that run with --resume=true"),
        ([f"--output_dir={tmp_path / 'y'}"], "needs --teacher="),
        ([f"--output_dir={tmp_path / 'y'}", "--resume=true"], "holds no checkpoint to resume"),
        ([f"--output_dir={student_dir}", "--resume=true", f"--teacher={teacher}"], "leave out --teacher"),
    ):
        proc = subprocess.run([_bin("tcfmp-distill"), *bad], env=_env(), capture_output=True, text=True, timeout=60)
        assert proc.returncode != 0 and message in proc.stderr and "Traceback" not in proc.stderr, proc.stderr


NO_INSTRUCTION_WARNING = "TC-FMP got no instruction"


def test_two_goal_pusht_lerobot_eval_on_the_moved_goal(tmp_path):
    """Two-goal PushT: convert 2 episodes of each goal's set with its paraphrase table, lerobot-train a tiny
    TC-FMP on the merged data (its instruction = a phrasing of each frame's task), then `lerobot-eval
    --env.type=pusht_goal --env.goal=lower_right` writes eval_info.json and passes the env's instruction to the
    policy; `--policy.instruction=` reaches it too (the guard names an unrelated one, not a paraphrase)."""
    data = tmp_path / "data"
    _run(
        [
            _bin("tcfmp-convert-pusht"),
            "--two-goal",
            "--root",
            str(data),
            "--episodes",
            "2",
            "--no-images",
            "--environment-state",
            "--no-progress",
            "--paraphrases",
            str(REPO / "configs" / "instructions" / "two_goal.json"),
        ],
        tmp_path,
    )
    train_dir = tmp_path / "train"
    _run(
        [
            _bin("lerobot-train"),
            "--dataset.repo_id=local/pusht_two_goal",
            f"--dataset.root={data}",
            "--dataset.video_backend=pyav",
            "--policy.type=tcfmp",
            "--policy.instruction_paraphrases=dataset",
            *TINY,
            "--policy.push_to_hub=false",
            "--policy.device=cpu",
            "--steps=2",
            "--batch_size=4",
            "--save_freq=2",
            "--log_freq=1",
            "--num_workers=0",
            compat.disable_tracking_flag(),
            f"--output_dir={train_dir}",
        ],
        tmp_path,
    )
    ckpt = train_dir / "checkpoints" / "last" / "pretrained_model"
    config = json.loads((ckpt / "config.json").read_text())
    assert config["type"] == "tcfmp" and config["instruction"] is None  # the text comes from data / env
    table = json.loads((data / "meta" / "instruction_paraphrases.json").read_text())["paraphrases"]
    assert len(config["known_instructions"]) == sum(1 + len(v) for v in table.values())

    eval_dir = tmp_path / "eval"
    proc = _run(
        [
            _bin("lerobot-eval"),
            f"--policy.path={ckpt}",
            "--policy.device=cpu",
            "--env.type=pusht_goal",
            "--env.goal=lower_right",
            "--env.obs_type=environment_state_agent_pos",
            "--env.episode_length=16",
            "--eval.n_episodes=1",
            *compat.eval_batch_flags(has_image=False, n_episodes=1, batch_size=1),
            f"--output_dir={eval_dir}",
        ],
        tmp_path,
    )
    # The env's task_description (the lower-right instruction) reached the policy as its task.
    assert NO_INSTRUCTION_WARNING not in proc.stdout + proc.stderr
    overall = json.loads((eval_dir / "eval_info.json").read_text())["overall"]
    assert overall["n_episodes"] == 1
    assert 0.0 <= overall["avg_max_reward"] <= 1.0 and 0.0 <= overall["pc_success"] <= 100.0
    assert all(Path(p).is_file() for p in overall["video_paths"])

    for instruction, warned in (("Steer the gray T to the green zone at the bottom right.", False), (UNRELATED, True)):
        proc = _run(
            [
                _bin("lerobot-eval"),
                f"--policy.path={ckpt}",
                "--policy.device=cpu",
                f"--policy.instruction={instruction}",
                "--env.type=pusht_goal",
                "--env.goal=lower_right",
                "--env.obs_type=environment_state_agent_pos",
                "--env.episode_length=4",
                "--eval.n_episodes=1",
                *compat.eval_batch_flags(has_image=False, n_episodes=1, batch_size=1),
                f"--output_dir={tmp_path / 'eval_instruction'}",
            ],
            tmp_path,
        )
        log = proc.stdout + proc.stderr
        assert (f"Instruction {instruction!r} is unlike every instruction" in log) is warned, log[-3000:]
        shutil.rmtree(tmp_path / "eval_instruction")
