"""Distillation of a teacher's guided sampler (`distill_teacher`): the student's chunk regresses the teacher's from
the same noise; the teacher is frozen, loaded once, never saved with the student."""

import pytest
import torch

from lerobot_tcfmp.tcfmp.modeling_tcfmp import TCFMPPolicy

from policy_helpers import tiny_config, tiny_policy, training_batch, with_fake_text


def _teacher(tmp_path, **overrides):
    teacher = tiny_policy(**overrides)
    teacher.save_pretrained(tmp_path / "teacher")
    return teacher, tmp_path / "teacher"


def _student(path, **overrides):
    torch.manual_seed(0)
    student = with_fake_text(TCFMPPolicy(tiny_config(distill_teacher=str(path), guidance_scale=1.0, **overrides)))
    return student


def test_a_student_equal_to_its_one_step_unguided_teacher_has_zero_loss(tmp_path):
    teacher, path = _teacher(tmp_path, guidance_scale=1.0, num_inference_steps=1)
    student = _student(path, num_inference_steps=1)
    student.load_state_dict(teacher.state_dict())
    loss, _ = student.forward(training_batch(student.config, batch_size=4))
    assert loss.item() == pytest.approx(0.0, abs=1e-10)


def test_the_target_is_the_teachers_guided_chunk_from_the_same_noise(tmp_path):
    teacher, path = _teacher(tmp_path, guidance_scale=4.0, num_inference_steps=10)
    student = _student(path, num_inference_steps=1, distill_teacher_steps=3, distill_teacher_time_grid="jump:0.9")
    batch = student._stack_images(training_batch(student.config, batch_size=4), add_time_dim=False)
    text_emb, has_text = student._encode_text(batch["task"], device=torch.device("cpu"))
    model = student.teacher_model()  # loading it draws random numbers (the weights' initialisation)
    torch.manual_seed(5)
    losses = student.model.distillation_loss(batch, text_emb, has_text, model)
    torch.manual_seed(5)
    noise = torch.randn_like(batch["action"])
    cfg = model.config
    assert (cfg.num_inference_steps, cfg.time_grid, cfg.time_grid_jump, cfg.guidance_scale) == (3, "jump", 0.9, 4.0)
    with torch.no_grad():
        target = model.sample_chunk(model.encode_observations(batch), text_emb, noise=noise, has_text=has_text)
        chunk = student.model.sample_chunk(student.model.encode_observations(batch), text_emb, noise=noise)
    assert torch.allclose(losses, ((chunk - target) ** 2).mean(dim=(1, 2)), atol=1e-6)


def test_the_loss_on_executed_actions_ignores_the_rest_of_the_chunk(tmp_path):
    _, path = _teacher(tmp_path, guidance_scale=4.0, num_inference_steps=2)
    student = _student(path, num_inference_steps=1, distill_loss_on_executed=True)
    cfg = student.config
    batch = student._stack_images(training_batch(cfg, batch_size=3), add_time_dim=False)
    text_emb, has_text = student._encode_text(batch["task"], device=torch.device("cpu"))
    teacher = student.teacher_model()
    start, stop = cfg.n_obs_steps - 1, cfg.n_obs_steps - 1 + cfg.n_action_steps
    assert 0 < start and stop < cfg.horizon  # both sides of the executed window exist in the tiny config
    real = teacher.sample_chunk

    def shifted(*args, **kwargs):  # the teacher's chunk changed outside the executed window only
        chunk = real(*args, **kwargs).clone()
        chunk[:, :start] += 5.0
        chunk[:, stop:] -= 5.0
        return chunk

    losses = {}
    for name, sample in (("real", real), ("shifted", shifted)):
        teacher.sample_chunk = sample
        torch.manual_seed(3)
        losses[name] = student.model.distillation_loss(batch, text_emb, has_text, teacher)
    assert torch.allclose(losses["real"], losses["shifted"])
    student.config.distill_loss_on_executed = False
    torch.manual_seed(3)
    assert (student.model.distillation_loss(batch, text_emb, has_text, teacher) > losses["real"] + 1.0).all()


def test_only_the_student_learns_and_only_the_student_is_saved(tmp_path):
    teacher, path = _teacher(tmp_path, guidance_scale=3.0)
    student = _student(path, num_inference_steps=2)
    loss, _ = student.forward(training_batch(student.config, batch_size=4))
    loss.backward()
    assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in student.model.velocity_net.parameters())
    assert all(p.grad is None for p in student.teacher_model().parameters())
    assert not any(k.startswith("_teacher") or "teacher" in k for k in student.state_dict())
    assert student.teacher_model() is student.teacher_model()  # loaded once


def test_bad_setups_name_the_fix(tmp_path):
    with pytest.raises(ValueError, match="guidance_scale=1"):
        tiny_config(distill_teacher=str(tmp_path), guidance_scale=3.0)
    with pytest.raises(ValueError, match="distill_teacher_steps"):
        tiny_config(distill_teacher=str(tmp_path), guidance_scale=1.0, distill_teacher_steps=0)
    with pytest.raises(ValueError, match="distill_teacher_time_grid.*jump:<t>"):
        tiny_config(distill_teacher=str(tmp_path), guidance_scale=1.0, distill_teacher_time_grid="jump")
    student = _student(tmp_path / "nowhere")
    with pytest.raises(FileNotFoundError, match="pretrained_model"):
        student.forward(training_batch(student.config, batch_size=2))


def test_a_teacher_saved_before_the_guard_loads_into_a_student_that_knows_its_instructions(tmp_path):
    """Old checkpoints have no known-instruction embeddings; a student built with a dataset records the dataset's
    tasks and fills the embeddings at its first step, so loading the teacher's weights into it must not fail."""
    teacher, path = _teacher(tmp_path, guidance_scale=3.0)
    assert not teacher.config.known_instructions
    cfg = tiny_config(
        distill_teacher=str(path), guidance_scale=1.0, known_instructions=["Push the block to goal zone."]
    )
    student = with_fake_text(TCFMPPolicy.from_pretrained(path, config=cfg))
    assert student.known_instruction_embeddings.abs().sum() == 0  # not in the file: filled at the first step
    for key, value in teacher.state_dict().items():
        assert torch.equal(value, student.state_dict()[key]), key
    student.forward(training_batch(student.config, batch_size=2))
    assert student.known_instruction_embeddings.norm(dim=-1).min() > 0
