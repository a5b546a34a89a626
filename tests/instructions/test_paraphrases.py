import json
from collections import Counter

import pytest
import torch

from lerobot_tcfmp.instructions.paraphrases import (
    ParaphraseSampler,
    check_table_covers,
    known_instructions,
    load_paraphrase_table,
    resolve_table_path,
)

TASK = "Push the block."


def write_table(path, paraphrases):
    path.write_text(json.dumps({"description": "test", "paraphrases": paraphrases}))
    return path


def test_table_drops_the_task_itself_and_duplicates(tmp_path):
    path = write_table(tmp_path / "t.json", {TASK: ["Move the block.", TASK, "Move the block.", "Shift it."]})
    assert load_paraphrase_table(path) == {TASK: ("Move the block.", "Shift it.")}


@pytest.mark.parametrize(
    ("content", "match"),
    [
        ("{not json", "not valid JSON"),
        (json.dumps({"paraphrases": {}}), "non-empty object"),
        (json.dumps([1, 2]), "non-empty object"),
        (json.dumps({"paraphrases": {TASK: "Move it."}}), "list of non-empty strings"),
        (json.dumps({"paraphrases": {TASK: ["ok", ""]}}), "list of non-empty strings"),
        (json.dumps({"paraphrases": {" ": ["ok"]}}), "empty task key"),
    ],
)
def test_bad_tables_are_named(tmp_path, content, match):
    path = tmp_path / "t.json"
    path.write_text(content)
    with pytest.raises(ValueError, match=match):
        load_paraphrase_table(path)


def test_missing_table_names_the_fix(tmp_path):
    with pytest.raises(FileNotFoundError, match="no paraphrase table"):
        load_paraphrase_table(tmp_path / "nope.json")


def test_dataset_value_reads_the_datasets_table(tmp_path):
    assert resolve_table_path("dataset", tmp_path) == tmp_path / "meta" / "instruction_paraphrases.json"
    assert resolve_table_path("x.json", tmp_path).name == "x.json"
    with pytest.raises(ValueError, match="no dataset"):
        resolve_table_path("dataset", None)


def test_a_table_for_other_tasks_is_refused():
    with pytest.raises(ValueError, match="none of the training instructions"):
        check_table_covers({"Open the door.": ("Open it.",)}, [TASK])
    check_table_covers({TASK: ("Move it.",)}, [TASK, "Other."])


def test_known_instructions_are_tasks_then_phrasings():
    table = {TASK: ("Move the block.",), "B.": ("C.", TASK)}
    assert known_instructions([TASK, "B.", "D."], table) == [TASK, "Move the block.", "B.", "C.", "D."]


def test_sampler_draws_every_phrasing_and_the_task_uniformly():
    sampler = ParaphraseSampler({TASK: ("A.", "B.", "C.")})
    g = torch.Generator().manual_seed(0)
    counts = Counter(sampler([TASK] * 4000, generator=g))
    assert set(counts) == {TASK, "A.", "B.", "C."}
    assert all(850 < c < 1150 for c in counts.values()), counts
    assert sampler(["Unknown."]) == ["Unknown."]  # a task without phrasings keeps its sentence
