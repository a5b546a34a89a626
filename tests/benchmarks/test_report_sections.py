"""The report's sections register themselves (`benchmarks/report_sections.py`): `report.py` renders them in their
order under the headings BENCHMARKS.md promises, every table names its evaluation seed range, and the intro counts
every result file the sections read."""

import pytest
import report
import report_sections


def test_the_sections_are_the_products_tables_in_order():
    headings = [s.heading for s in report.load_sections()]
    assert headings == [
        "PushT main job (state, CPU)",
        "PushT main job (image, CPU)",
        "Table I: PushT comparison",
        "Table II: bimanual insertion comparison",
        "Two-goal PushT",
        "Instructions in other words",
        "Inference latency",
        "Few-pass sampling",
        "Acting while thinking: inference delay and RTC",
        "Bimanual insertion: scripted expert",
        "Experiments",
    ]
    anchors = [report_sections.anchor(h) for h in headings]
    assert anchors == [
        "pusht-main-job-state-cpu",
        "pusht-main-job-image-cpu",
        "table-i-pusht-comparison",
        "table-ii-bimanual-insertion-comparison",
        "two-goal-pusht",
        "instructions-in-other-words",
        "inference-latency",
        "few-pass-sampling",
        "acting-while-thinking-inference-delay-and-rtc",
        "bimanual-insertion-scripted-expert",
        "experiments",
    ]


def test_a_heading_registers_once():
    with pytest.raises(ValueError, match="registered twice"):
        report_sections.section(99, "Two-goal PushT")(lambda ctx: [])


def test_seed_ranges_name_the_test_and_validation_ranges():
    assert report_sections.seed_range(range(100000, 100050)) == "100000-100049 (test range)"
    assert report_sections.seed_range(range(200000, 200100)) == "200000-200099 (validation range)"
    assert report_sections.seed_range([0, 1, 2]) == "0-2"
    assert report_sections.seed_range([100000, 100002]) == "100000-100002 (2 of them) (test range)"
    assert report_sections.seed_range([]) == "no seeds recorded"


def test_an_empty_results_folder_gives_the_intro_and_the_empty_tables(tmp_path):
    out = tmp_path / "BENCHMARKS.md"
    text = report.build_report(tmp_path / "results", out)
    assert out.read_text() == text
    assert "from 0 result files" in text and "**Evaluation seeds.**" in text and "validation range" in text
    headings = [line for line in text.splitlines() if line.startswith("## ")]
    assert headings == [
        "## PushT main job (state, CPU)",
        "## Table I: PushT comparison",
        "## Table II: bimanual insertion comparison",
        "## Experiments",
    ]
    assert "Not run yet" in text and text.count("| not run |") >= 7


def test_the_committed_report_has_each_heading_once_and_every_table_names_its_seeds(tmp_path):
    text = report.build_report(report.REPO_ROOT / "benchmarks" / "results", tmp_path / "BENCHMARKS.md")
    for s in report.load_sections():
        assert text.count(f"\n## {s.heading}\n") == 1, s.heading
    sections = text.split("\n## ")[1:]
    for part in sections[:6]:  # the evaluated benchmarks: main jobs, Table I, Table II, two-goal, instructions
        assert "(test range)" in part, part.splitlines()[0]
    assert "(validation range)" in sections[5]  # the instructions' settings, chosen on validation seeds
    assert (
        "no evaluation seeds" in sections[6] and "(validation range)" in sections[7] and "(test range)" in sections[7]
    )
    assert "(test range)" in sections[8] and "seeds 0-99" in sections[9]
    assert "the paper's setting" not in text.replace("not the paper's setting", "")
