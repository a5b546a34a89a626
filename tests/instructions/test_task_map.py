import pytest
import torch

from lerobot_tcfmp.instructions.paraphrases import task_rows
from lerobot_tcfmp.instructions.task_map import TaskMap


def clusters(n=20, dim=8, seed=0):
    g = torch.Generator().manual_seed(seed)
    centres = torch.eye(dim)[:2] * 3
    points = torch.cat([centres[i] + 0.3 * torch.randn(n, dim, generator=g) for i in (0, 1)])
    return torch.nn.functional.normalize(points, dim=-1), [0] * n + [n] * n  # rows 0 and n: the task sentences


def test_instructions_map_to_the_row_of_their_tasks_sentence():
    known, rows = clusters()
    mapper = TaskMap(known, rows)
    probes = torch.nn.functional.normalize(
        torch.tensor([[2.5, 0.4, 0, 0, 0, 0, 0, 0], [0.3, 2.0, 0, 0, 0, 0, 0, 0]]), dim=-1
    )
    assert mapper(probes).tolist() == [0, 20]


def test_one_task_takes_every_instruction():
    known, _ = clusters()
    assert TaskMap(known, [3] * len(known))(torch.randn(5, 8)).tolist() == [3] * 5


def test_labels_must_cover_the_known_instructions():
    known, rows = clusters()
    with pytest.raises(ValueError, match="task labels for"):
        TaskMap(known, rows[:-1])


def test_task_rows_point_each_phrasing_at_its_task():
    known = ["A.", "a1", "a2", "B.", "b1", "loose"]
    table = {"A.": ("a1", "a2"), "B.": ("b1",)}
    assert task_rows(known, ["A.", "B."], table) == [0, 0, 0, 3, 3, 5]
    assert task_rows(["X.", "Y."], ["X.", "Y."], None) == [0, 1]
