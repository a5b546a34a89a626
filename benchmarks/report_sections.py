"""The registry of BENCHMARKS.md's sections and of the README's headline rows.

A section is a function `(Context) -> list[str]` (markdown lines, "" where it has nothing to show) that a
`report_<name>.py` module beside this one registers with `@section(order, heading)`; `report.py` imports every
`report_*.py` module and renders the registered sections by `order`. A new table is a new module, not an edit
of `report.py`. A module may also register `@headline(order)`: a function `(Context) -> list[HeadlineRow]`
giving the rows of README.md's headline table (`report.headline_table`), each linking its section.
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from lerobot_tcfmp.rollout.evaluate import EVAL_START_SEED  # the test range: EVAL_START_SEED...

# The validation range, for choosing settings (`--eval-start-seed 200000`; experiments/checkpoint_selection.py).
VALIDATION_START_SEED = 200_000


@dataclass
class Context:
    """What every section is given: the results folder, the markdown file it writes into (links are relative
    to its folder), whether `--quick` smoke results count, the results folder as commands should name it, and
    the set of result files the sections read (the intro counts them)."""

    results: Path
    out: Path
    include_quick: bool = False
    results_arg: str = "benchmarks/results"
    plot: Path | None = None  # Table I's plot (default `<results>/return_by_prompt.png`)
    used: set[Path] = field(default_factory=set)

    def link(self, path: Path) -> str:
        """`path` relative to the markdown file's folder."""
        return Path(os.path.relpath(path, self.out.parent)).as_posix()

    def use(self, paths) -> None:
        """Count result files (paths or runs with a `_path`) as read by the report."""
        for p in paths:
            self.used.add(Path(p["_path"] if isinstance(p, dict) else p).resolve())


@dataclass(frozen=True)
class Section:
    order: int
    heading: str  # the `## ` heading (its GitHub anchor is `anchor(heading)`)
    render: Callable[[Context], list[str]]


@dataclass(frozen=True)
class HeadlineRow:
    """One row of README's headline table: what, the number(s), on which evaluation seeds, the command."""

    order: float
    benchmark: str
    result: str
    evaluation: str
    command: str
    heading: str  # the BENCHMARKS.md section it links


SECTIONS: list[Section] = []
HEADLINES: list[tuple[int, Callable[[Context], list[HeadlineRow]]]] = []


def section(order: int, heading: str):
    """Register a BENCHMARKS.md section (a function of the `Context`) under the `## heading`."""

    def register(render: Callable[[Context], list[str]]):
        if any(s.heading == heading for s in SECTIONS):
            raise ValueError(f"section {heading!r} registered twice")
        SECTIONS.append(Section(order, heading, render))
        return render

    return register


def headline(order: int):
    """Register a function giving rows of README's headline table."""

    def register(rows: Callable[[Context], list[HeadlineRow]]):
        HEADLINES.append((order, rows))
        return rows

    return register


def anchor(heading: str) -> str:
    """GitHub's anchor of a markdown heading: lower case, punctuation dropped, spaces to hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def seed_range(seeds) -> str:
    """ "100000-100099 (test range)" / "(validation range)" for a collection of env seeds."""
    seeds = sorted(set(seeds))
    if not seeds:
        return "no seeds recorded"
    span = f"{seeds[0]}-{seeds[-1]}" if len(seeds) > 1 else str(seeds[0])
    gaps = "" if seeds[-1] - seeds[0] + 1 == len(seeds) else f" ({len(seeds)} of them)"
    if VALIDATION_START_SEED <= seeds[0]:
        kind = " (validation range)"
    elif EVAL_START_SEED <= seeds[0] and seeds[-1] < VALIDATION_START_SEED:
        kind = " (test range)"
    else:
        kind = ""
    return span + gaps + kind
