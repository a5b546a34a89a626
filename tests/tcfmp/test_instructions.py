"""TC-FMP and its instructions: paraphrases drawn in training, the known instructions saved, the guard."""

import json
import logging
from types import SimpleNamespace

import pandas as pd
import pytest
import torch

from lerobot_tcfmp.instructions.guard import UnknownInstructionError
from lerobot_tcfmp.tcfmp.modeling_tcfmp import TCFMPPolicy

from policy_helpers import step_observation, tiny_config, training_batch, with_fake_text

TASK = "Push the block to goal zone."
PHRASINGS = ["Move the block to the goal.", "Shift the block onto the goal zone."]


def dataset_meta(root, tasks=(TASK,)):
    """What `make_policy` hands a policy: the dataset's tasks table and root."""
    return SimpleNamespace(tasks=pd.DataFrame({"task_index": range(len(tasks))}, index=list(tasks)), root=root)


def training_policy(tmp_path, **overrides):
    (tmp_path / "meta").mkdir(parents=True, exist_ok=True)
    (tmp_path / "meta" / "instruction_paraphrases.json").write_text(json.dumps({"paraphrases": {TASK: PHRASINGS}}))
    torch.manual_seed(0)
    cfg = tiny_config(instruction_paraphrases="dataset", **overrides)
    return with_fake_text(TCFMPPolicy(cfg, dataset_meta=dataset_meta(tmp_path)))


def test_training_draws_phrasings_and_records_the_known_instructions(tmp_path):
    policy = training_policy(tmp_path)
    assert policy.config.known_instructions == [TASK, *PHRASINGS]
    assert not policy.known_instruction_embeddings.any()  # filled at the first training step
    for _ in range(5):
        policy.forward(training_batch(policy.config, batch_size=8, tasks=[TASK] * 8))
    encoded = {t for call in policy.fake_encode.calls for t in call}
    assert encoded == {TASK, *PHRASINGS}
    expected = policy.text_encoder([TASK, *PHRASINGS])
    assert torch.equal(policy.known_instruction_embeddings, expected)


def test_known_instructions_and_embeddings_survive_save_and_load(tmp_path):
    policy = training_policy(tmp_path / "data")
    policy.forward(training_batch(policy.config))
    policy.save_pretrained(tmp_path / "ckpt")
    loaded = TCFMPPolicy.from_pretrained(tmp_path / "ckpt")
    assert loaded.config.known_instructions == [TASK, *PHRASINGS]
    assert loaded.config.instruction_paraphrases == "dataset"
    assert torch.equal(loaded.known_instruction_embeddings, policy.known_instruction_embeddings)


def test_config_instruction_is_the_known_task(tmp_path):
    (tmp_path / "p.json").write_text(json.dumps({"paraphrases": {"Go.": ["Go now."]}}))
    cfg = tiny_config(instruction="Go.", instruction_paraphrases=str(tmp_path / "p.json"))
    policy = TCFMPPolicy(cfg, dataset_meta=dataset_meta(tmp_path))
    assert policy.config.known_instructions == ["Go.", "Go now."]


def test_a_table_without_the_training_tasks_is_refused(tmp_path):
    (tmp_path / "p.json").write_text(json.dumps({"paraphrases": {"Open the door.": ["Open it."]}}))
    with pytest.raises(ValueError, match="none of the training instructions"):
        TCFMPPolicy(tiny_config(instruction_paraphrases=str(tmp_path / "p.json")), dataset_meta=dataset_meta(tmp_path))


def test_without_a_table_the_dataset_tasks_are_known(tmp_path):
    policy = TCFMPPolicy(tiny_config(), dataset_meta=dataset_meta(tmp_path, tasks=("A.", "B.")))
    assert policy.config.known_instructions == ["A.", "B."]


def test_embedding_noise_perturbs_and_renormalises(tmp_path, monkeypatch):
    policy = training_policy(tmp_path, text_embedding_noise=0.3)
    seen = []
    monkeypatch.setattr(policy.model, "compute_loss", lambda batch, emb, has: seen.append(emb) or emb.sum() * 0)
    policy.compute_losses(training_batch(policy.config, batch_size=4, tasks=[TASK] * 4))
    clean = torch.nn.functional.normalize(policy.text_encoder([TASK]), dim=-1)
    assert torch.allclose(seen[0].norm(dim=-1), torch.ones(4))
    assert (seen[0] @ clean.T).max() < 0.999  # every row moved off every clean phrasing's direction


def trained_policy(tmp_path, **overrides):
    policy = training_policy(tmp_path, **overrides)
    policy.forward(training_batch(policy.config))
    return policy.eval()


def test_guard_warns_once_for_an_unknown_instruction(tmp_path, caplog):
    policy = trained_policy(tmp_path)
    with caplog.at_level(logging.WARNING):
        for _ in range(3):
            policy.select_action(step_observation(policy.config, task="Fold the towel."))
        policy.reset()
        for _ in range(3):
            policy.select_action(step_observation(policy.config, task=PHRASINGS[0]))
    warnings = [r.getMessage() for r in caplog.records if r.levelno >= logging.WARNING]
    assert len(warnings) == 1 and "'Fold the towel.'" in warnings[0] and "nearest is" in warnings[0]


def test_guard_strict_refuses_and_off_is_silent(tmp_path, caplog):
    policy = trained_policy(tmp_path, instruction_guard="strict")
    with pytest.raises(UnknownInstructionError):
        policy.select_action(step_observation(policy.config, task="Fold the towel."))
    policy.reset()
    policy.select_action(step_observation(policy.config, task=TASK))  # a known one runs
    quiet = trained_policy(tmp_path, instruction_guard="off")
    with caplog.at_level(logging.WARNING):
        quiet.select_action(step_observation(quiet.config, task="Fold the towel."))
    assert not [r for r in caplog.records if r.levelno >= logging.WARNING]


def test_another_text_encoder_at_inference_is_named(tmp_path, caplog):
    policy = training_policy(tmp_path / "data")
    policy.forward(training_batch(policy.config))
    policy.save_pretrained(tmp_path / "ckpt")
    loaded = TCFMPPolicy.from_pretrained(tmp_path / "ckpt")
    with_fake_text(loaded)
    loaded.text_encoder._cache.clear()
    loaded.text_encoder = type(loaded.text_encoder)(lambda: lambda texts: -loaded.fake_encode(texts), 8)
    with caplog.at_level(logging.WARNING):
        loaded.eval().select_action(step_observation(loaded.config, task=TASK))
    assert any("embeds this policy's training instructions differently" in r.getMessage() for r in caplog.records)


def test_old_checkpoints_without_known_instructions_run_unguarded():
    policy = with_fake_text(TCFMPPolicy(tiny_config(instruction_guard="strict"))).eval()
    assert not hasattr(policy, "known_instruction_embeddings")
    policy.select_action(step_observation(policy.config, task="Anything at all."))
    assert "known_instruction_embeddings" not in policy.state_dict()


@pytest.mark.parametrize(
    ("overrides", "match"),
    [
        ({"instruction_guard": "loud"}, "instruction_guard"),
        ({"instruction_guard_threshold": 1.5}, "instruction_guard_threshold"),
        ({"text_embedding_noise": -0.1}, "text_embedding_noise"),
        ({"use_text": False, "cfg_drop_prob": 0.0, "text_embedding_noise": 0.1}, "use_text=false"),
    ],
)
def test_bad_instruction_settings_are_named(overrides, match):
    with pytest.raises(ValueError, match=match):
        tiny_config(**overrides)


def test_a_config_instruction_says_once_that_it_overrides_the_task(caplog):
    policy = with_fake_text(TCFMPPolicy(tiny_config(instruction="Go."))).eval()
    with caplog.at_level(logging.INFO):
        for _ in range(10):  # two chunks
            policy.select_action(step_observation(policy.config, task="Fold the towel."))
    told = [r.getMessage() for r in caplog.records if "is used; the batch's task" in r.getMessage()]
    assert told == ["config.instruction 'Go.' is used; the batch's task 'Fold the towel.' is not "
                    "(--policy.instruction=null lets the task through)."]  # fmt: skip
    assert policy.fake_encode.calls == [["Go."]]


def two_task_policy(tmp_path, **overrides):
    table = {"Go left.": ["Head to the left.", "Left, please."], "Go right.": ["Head to the right.", "Right, please."]}
    tmp_path.mkdir(parents=True, exist_ok=True)
    (tmp_path / "p.json").write_text(json.dumps({"paraphrases": table}))
    cfg = tiny_config(instruction_paraphrases=str(tmp_path / "p.json"), **overrides)
    policy = with_fake_text(TCFMPPolicy(cfg, dataset_meta=dataset_meta(tmp_path, tasks=("Go left.", "Go right."))))
    policy.forward(training_batch(policy.config, tasks=["Go left.", "Go right."] * 2))
    return policy.eval()


def captured_text(policy, monkeypatch, task):
    seen = []
    original = policy.inference_model.generate_actions

    def spy(obs, text_emb, **kwargs):
        seen.append(text_emb)
        return original(obs, text_emb, **kwargs)

    monkeypatch.setattr(policy.inference_model, "generate_actions", spy)
    policy.reset()
    policy.select_action(step_observation(policy.config, task=task))
    return seen[0]


def test_task_mapping_conditions_on_the_named_tasks_sentence(tmp_path, monkeypatch):
    policy = two_task_policy(tmp_path, instruction_mapping="task")
    assert policy.config.known_instruction_tasks == [0, 0, 0, 3, 3, 3]
    right = policy.text_encoder(["Go right."])
    assert torch.equal(captured_text(policy, monkeypatch, "Right, please."), right)
    assert torch.equal(captured_text(policy, monkeypatch, "Go right."), right)
    plain = two_task_policy(tmp_path / "plain")
    assert torch.equal(captured_text(plain, monkeypatch, "Right, please."), plain.text_encoder(["Right, please."]))


def test_task_mapping_of_a_checkpoint_saved_without_task_labels_reads_its_table(tmp_path, monkeypatch):
    policy = two_task_policy(tmp_path)
    policy.config.known_instruction_tasks = []  # as saved before the labels existed
    policy.config.instruction_mapping = "task"
    assert torch.equal(captured_text(policy, monkeypatch, "Left, please."), policy.text_encoder(["Go left."]))


def test_task_mapping_without_labels_refuses_a_table_that_is_gone(tmp_path, monkeypatch):
    """A label-less checkpoint whose table path no longer exists is refused with the fix, never mapped with every
    phrasing as its own task (what a missing table silently did before; session 35)."""
    policy = two_task_policy(tmp_path)
    policy.config.known_instruction_tasks = []
    policy.config.instruction_mapping = "task"
    policy.config.instruction_paraphrases = str(tmp_path / "gone.json")
    with pytest.raises(ValueError, match="--policy.instruction_paraphrases=<the table>"):
        captured_text(policy, monkeypatch, "Left, please.")


def test_task_mapping_needs_known_instructions():
    policy = with_fake_text(TCFMPPolicy(tiny_config(instruction_mapping="task"))).eval()
    with pytest.raises(ValueError, match="instruction_mapping='task' needs"):
        policy.select_action(step_observation(policy.config, task="Anything."))
