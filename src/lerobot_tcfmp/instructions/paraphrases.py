"""Paraphrase tables: several phrasings of each task, drawn per training window.

A table is a JSON file

    {"description": "...", "paraphrases": {"<task string>": ["<phrasing>", ...], ...}}

whose keys are a dataset's task strings (LeRobot's `meta/tasks`, each frame's `task`) or the config's
`instruction`. In training each window's instruction is replaced by one of its task's phrasings, the task's
own sentence included, drawn uniformly; a task without an entry keeps its sentence. The table is named by
`--policy.instruction_paraphrases=FILE`, or shipped inside a dataset as `meta/instruction_paraphrases.json`
(`tcfmp-convert-pusht --paraphrases FILE` writes it) and named by `--policy.instruction_paraphrases=dataset`.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Iterable, Sequence
from pathlib import Path

import torch

logger = logging.getLogger("lerobot_tcfmp.instructions")

# The file a dataset ships its table in, under its root.
DATASET_TABLE = Path("meta") / "instruction_paraphrases.json"
# `instruction_paraphrases` value that reads the dataset's own table.
FROM_DATASET = "dataset"


def load_paraphrase_table(path: str | Path) -> dict[str, tuple[str, ...]]:
    """Read and check a table: task -> its phrasings (the task itself not repeated, duplicates dropped)."""
    path = Path(path).expanduser()
    if not path.is_file():
        raise FileNotFoundError(
            f"instruction_paraphrases: no paraphrase table at {path}. Pass the path of a JSON file "
            '{"paraphrases": {"<task>": ["<phrasing>", ...]}} (e.g. configs/instructions/pusht.json), or null.'
        )
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise ValueError(f"instruction_paraphrases: {path} is not valid JSON ({e}).") from None
    table = data.get("paraphrases") if isinstance(data, dict) else None
    if not isinstance(table, dict) or not table:
        raise ValueError(
            f'instruction_paraphrases: {path} must hold a non-empty object under "paraphrases" mapping each task '
            'string to a list of phrasings, {"paraphrases": {"<task>": ["<phrasing>", ...]}}.'
        )
    checked = {}
    for task, phrasings in table.items():
        if not isinstance(phrasings, list) or not all(isinstance(p, str) and p.strip() for p in phrasings):
            raise ValueError(
                f"instruction_paraphrases: the phrasings of {task!r} in {path} must be a list of non-empty strings."
            )
        if not task.strip():
            raise ValueError(f"instruction_paraphrases: {path} has an empty task key; keys are task strings.")
        checked[task] = tuple(dict.fromkeys(p for p in phrasings if p != task))
    return checked


def resolve_table_path(value: str, dataset_root: str | Path | None) -> Path:
    """The file `instruction_paraphrases` names: `value` itself, or the dataset's table for "dataset"."""
    if value != FROM_DATASET:
        return Path(value)
    if dataset_root is None:
        raise ValueError(
            "instruction_paraphrases='dataset' reads <dataset root>/meta/instruction_paraphrases.json, but no "
            "dataset is known here; pass the table's path instead."
        )
    return Path(dataset_root) / DATASET_TABLE


def check_table_covers(table: dict[str, Sequence[str]], tasks: Iterable[str]) -> None:
    """Raise unless at least one training task has phrasings (a table for another dataset does nothing)."""
    tasks = list(tasks)
    if not any(t in table for t in tasks):
        raise ValueError(
            f"instruction_paraphrases: none of the training instructions {tasks[:3]}{'...' if len(tasks) > 3 else ''} "
            f"is a key of the table (keys: {list(table)[:3]}...). Keys must be the dataset's task strings, or the "
            "config's `instruction` when it is set."
        )


def training_table(value: str, tasks: Sequence[str], dataset_root: str | Path | None) -> dict[str, tuple[str, ...]]:
    """The table `instruction_paraphrases=value` names, read and checked against the training `tasks`."""
    path = resolve_table_path(value, dataset_root)
    table = load_paraphrase_table(path)
    check_table_covers(table, tasks)
    logger.info("Paraphrase table %s: %d phrasings of %d tasks", path, sum(map(len, table.values())), len(table))
    return table


def known_instructions(tasks: Iterable[str], table: dict[str, Sequence[str]] | None) -> list[str]:
    """Every instruction a policy trains on, in order: each task, then its phrasings; no duplicates."""
    table = table or {}
    return list(dict.fromkeys(s for t in tasks for s in (t, *table.get(t, ()))))


def task_rows(known: Sequence[str], tasks: Iterable[str], table: dict[str, Sequence[str]] | None) -> list[int]:
    """For each known instruction, the row in `known` of the task it phrases (a task is its own); instructions of
    no listed task count as their own task."""
    row = {s: i for i, s in enumerate(known)}
    owner = {}
    for task in tasks:
        for s in (task, *(table or {}).get(task, ())):
            owner.setdefault(s, task)
    return [row.get(owner.get(s, s), i) for i, s in enumerate(known)]


class ParaphraseSampler:
    """Replace each instruction by a uniformly drawn phrasing of its task (its own sentence included)."""

    def __init__(self, table: dict[str, Sequence[str]]):
        self.banks = {task: (task, *phrasings) for task, phrasings in table.items()}

    def __call__(self, texts: Sequence[str], generator: torch.Generator | None = None) -> list[str]:
        out = []
        for text in texts:
            bank = self.banks.get(text)
            if bank is None or len(bank) == 1:
                out.append(text)
            else:
                out.append(bank[int(torch.randint(len(bank), (1,), generator=generator))])
        return out
