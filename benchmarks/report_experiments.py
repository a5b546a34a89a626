"""BENCHMARKS.md's last section: links to the probes and recipe trials, frozen in docs/experiments/*.md (each
file's first heading is its title), and to experiments/README.md (the scripts that are kept runnable).
Registered with `report_sections`."""

from __future__ import annotations

from report_sections import Context, section

from lerobot_tcfmp.benchmarking.provenance import REPO_ROOT

HEADING = "Experiments"
DOCS = REPO_ROOT / "docs" / "experiments"


def _title(path) -> str:
    for line in path.read_text().splitlines():
        if line.startswith("# "):
            return line[2:].strip()
    return path.stem


@section(90, HEADING)
def experiments_section(ctx: Context) -> list[str]:
    docs = sorted(p for p in DOCS.glob("*.md") if p.name != "README.md")
    lines = [
        "Probes and recipe trials: what was tried before the settings above, and why they are as they are. Their "
        "tables are frozen (generated once from the result files, then kept as text; their scripts are in the "
        "repository's history or in experiments/). Most were evaluated on the test range.",
        "",
    ]
    lines += [f"- [{_title(p)}]({ctx.link(p)})" for p in docs]
    index = DOCS / "README.md"
    if index.is_file():
        lines.append(f"- [Index of docs/experiments]({ctx.link(index)})")
    lines += [
        f"- [experiments/README.md]({ctx.link(REPO_ROOT / 'experiments' / 'README.md')}): the runnable trials",
        "",
    ]
    return lines
