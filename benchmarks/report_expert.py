"""BENCHMARKS.md's scripted-expert section: `<results>/insertion_expert.md` (`benchmarks/insertion_expert.py`),
embedded under this section's heading, and the expert's success on the test range from
`<results>/insertion/reference_<noise>.json` (`benchmarks/insertion_reference.py`). Registered with
`report_sections`."""

from __future__ import annotations

import json

from report_sections import Context, section, seed_range

HEADING = "Bimanual insertion: scripted expert"


def reference_lines(ctx: Context) -> list[str]:
    rows = []
    for path in sorted((ctx.results / "insertion").glob("reference_*.json")):
        ref = json.loads(path.read_text())
        ctx.use([path])
        expert = ref.get("expert") or {}
        if not expert.get("successes"):
            continue
        n, ok = len(expert["successes"]), sum(bool(s) for s in expert["successes"])
        mean = sum(expert["returns"]) / len(expert["returns"])
        rows.append(
            f"| {ref['noise']} | {ok}/{n} ({100 * ok / n:.0f} %) | {mean:.1f} | {seed_range(ref['seeds'])} | "
            f"`python benchmarks/insertion_reference.py --noise {ref['noise']}` |"
        )
    if not rows:
        return []
    return [
        "### Expert success on the test range",
        "",
        "The same expert on the seeds Table II evaluates on (its normalised return's reference):",
        "",
        "| noise | success | mean return | env seeds | command |",
        "|---|---|---|---|---|",
        *rows,
        "",
    ]


@section(60, HEADING)
def expert_section(ctx: Context) -> list[str]:
    path = ctx.results / "insertion_expert.md"
    if not path.is_file():
        return []
    ctx.use([path])
    text = path.read_text().strip().splitlines()
    if text and text[0].startswith("#"):  # the file's own title: this section's heading replaces it
        text = text[1:]
    levels = [len(line) - len(line.lstrip("#")) for line in text if line.startswith("#")]
    shift = 3 - min(levels, default=3)  # its headings nest under this section's
    text = ["#" * shift + line if line.startswith("#") else line for line in text] if shift > 0 else text
    return [
        f"(`{ctx.results_arg}/insertion_expert.md`, written by `benchmarks/insertion_expert.py`, embedded; the "
        "expert's success there is on env seeds 0-99 (`--seeds 100`), the range demonstrations are recorded from, "
        "neither the test nor the validation range; no setting is chosen from it.)",
        *text,
        "",
        *reference_lines(ctx),
    ]
