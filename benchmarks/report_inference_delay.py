"""BENCHMARKS.md's inference-delay section: `<results>/inference_delay/*.json` (`benchmarks/inference_delay.py`),
success per (delay, execution mode) over training seeds, RTC and naive switching each against d = 0 (the
report's Welch test), and the per-chunk cost of RTC's guidance. Registered with `report_sections`."""

from __future__ import annotations

from pathlib import Path

from report_sections import Context, section, seed_range
from report_stats import difference, fmt_difference, fmt_mean_std, read_json_files, spread, verdict

HEADING = "Acting while thinking: inference delay and RTC"
MODE_LABELS = {"sync": "synchronous (the env waits)", "naive": "naive switching", "rtc": "RTC"}


def _cells(runs: list[dict]) -> dict[tuple[int, str], dict]:
    """(delay, mode) -> {"success": spread, "reward": spread, "seeds": env seeds} over the runs (one per seed)."""
    by_cell: dict[tuple[int, str], dict] = {}
    for run in runs:
        for c in run["cells"]:
            cell = by_cell.setdefault((c["delay"], c["mode"]), {"success": [], "reward": [], "runs": [], "seeds": []})
            cell["success"].append(c["pc_success"])
            cell["reward"].append(100 * c["avg_max_reward"])
            cell["runs"].append(run["_name"])  # one run per training seed: the cells pair on it
            cell["seeds"] += c["seeds"]
    return {
        k: {
            "success": spread(v["success"], v["runs"]),
            "reward": spread(v["reward"], v["runs"]),
            "seeds": v["seeds"],
            "runs": v["runs"],
        }
        for k, v in sorted(by_cell.items())
    }


def rtc_setting(run: dict) -> str:
    """How a run's RTC cells plan: the guidance settings, or the trained action prefix."""
    if run.get("rtc_method") == "action_prefix":
        return f"action prefix (trained d <= {run['policy_config']['rtc_prefix_max_delay']})"
    rtc = run["rtc"]
    if rtc.get("inpainting") == "replacement":
        return f"replacement, {rtc['prefix_attention_schedule']} weights"
    return f"{rtc['prefix_attention_schedule']}, max guidance weight {rtc['max_guidance_weight']:g}"


def execution_label(run: dict, mode: str) -> str:
    """The execution mode, with the execution horizon where the run set one (`--n-action-steps`)."""
    horizon = run["budget"].get("n_action_steps")
    return MODE_LABELS[mode] + (f", H_a = {horizon}" if horizon is not None else "")


def run_folder(checkpoint: str) -> str:
    """The training run a `<run>[/train]/checkpoints/<step>/pretrained_model` folder belongs to."""
    return next(p for p in reversed(Path(checkpoint).parts[:-3]) if p != "train")


def _runs(ctx: Context, folder: Path) -> list[dict]:
    runs = [r for r in read_json_files(folder) if r.get("benchmark") == "inference_delay" and r.get("cells")]
    runs = [r for r in runs if ctx.include_quick or r["budget"]["episodes"] >= 50]
    for r in runs:
        r["_name"] = Path(r["_path"]).stem
    ctx.use(runs)
    return runs


def validation_lines(ctx: Context, folder: Path, note: str | None = None) -> list[str]:
    """RTC's settings tried on the validation range (`<folder>/*.json`, `--start-seed 200000`): one row per cell;
    `note` replaces the sentence that ends the table's caption."""
    runs = [r for r in read_json_files(folder) if r.get("benchmark") == "inference_delay"]
    if not runs:
        return []
    ctx.use(runs)
    rows, seeds = [], []
    for r in runs:
        for c in r["cells"]:
            setting = "none" if c["mode"] != "rtc" else rtc_setting(r)
            rows.append(
                f"| {c['delay']} | {execution_label(r, c['mode'])} | {setting} | {c['pc_success']:.1f} | "
                f"{100 * c['avg_max_reward']:.1f} | `{Path(r['_path']).name}` |"
            )
            seeds += c["seeds"]
    return [
        f"On the validation range (one checkpoint, `{run_folder(runs[0]['checkpoint'])}`, "
        f"{runs[0]['budget']['episodes']} episodes per cell, env seeds {seed_range(seeds)}; `--start-seed 200000`"
        + (
            note
            if note is not None
            else " `--rtc-schedule S --rtc-max-guidance-weight B`). The table above uses LeRobot's defaults, which "
            "were not chosen on these seeds:"
            if runs[0].get("rtc_method", "guided") == "guided"
            else "), a check before the test range:"
        ),
        "",
        "| d | execution | RTC setting | success % | avg max reward x 100 | file |",
        "|---|---|---|---|---|---|",
        *rows,
        "",
    ]


def results_lines(runs: list[dict]) -> list[str]:
    """The table over training seeds, RTC against naive switching, and the per-chunk cost of RTC."""
    cells = _cells(runs)
    base = cells.get((0, "sync"))
    lines = [
        f"Runs: {', '.join('`' + r['_name'] + '`' for r in runs)}; {runs[0]['budget']['episodes']} episodes per "
        f"cell and run, env seeds {seed_range(base['seeds'] if base else [])}.",
        "",
        "| d | execution | success % | avg max reward x 100 | success - d = 0 (Welch, 95 %) | training seeds |",
        "|---|---|---|---|---|---|",
    ]
    for (delay, mode), cell in cells.items():
        versus = ""
        if base is not None and (delay, mode) != (0, "sync"):
            d = difference(cell["success"], base["success"])
            versus = f"{fmt_difference(d)} ({verdict(d)})"
        lines.append(
            f"| {delay} | {MODE_LABELS[mode]} | {fmt_mean_std(cell['success'])} | {fmt_mean_std(cell['reward'])} | "
            f"{versus} | {len(cell['runs'])} |"
        )
    lines.append("")
    rtc_vs_naive = []
    for (delay, mode), cell in cells.items():
        naive = cells.get((delay, "naive"))
        if mode == "rtc" and naive is not None:
            d = difference(cell["success"], naive["success"])
            rtc_vs_naive.append(f"d = {delay}: {fmt_difference(d)} ({verdict(d)})")
    if rtc_vs_naive:
        lines += ["RTC - naive switching, success points: " + "; ".join(rtc_vs_naive) + ".", ""]
    latencies = [
        (r["_name"], r["latency"], r.get("machine", {}).get("cpu_model", "not recorded"))
        for r in runs
        if r.get("latency")
    ]
    if latencies:
        lines += [
            "Per-chunk cost of RTC (batch 1, the checkpoint's sampler, d = 2, median of "
            f"{latencies[0][1]['chunks']} chunks each, interleaved; one run's machine each):",
            "",
            "| run | plain chunk (ms) | with RTC (ms) | extra | CPU |",
            "|---|---|---|---|---|",
            *(
                f"| `{name}` | {lat['plain_ms_median']:.1f} | {lat['rtc_ms_median']:.1f} | "
                f"{lat['rtc_extra_pct']:+.1f} % | {cpu} |"
                for name, lat, cpu in latencies
            ),
            "",
        ]
    return lines


@section(55, HEADING)
def inference_delay_section(ctx: Context) -> list[str]:
    folder = ctx.results / "inference_delay"
    guided, prefixed = _runs(ctx, folder), _runs(ctx, folder / "action_prefix")
    if not guided and not prefixed:
        return []
    lines = [
        "The env advances d control steps while each chunk is computed (simulated exactly, not by wall clock): the "
        "robot keeps running the previous chunk's next d actions, then switches to the new chunk at its index d. "
        "`naive` switches without care for the seam; `RTC` plans the new chunk knowing the previous chunk's "
        "leftover. d = 0 is the synchronous receding horizon, the upper bound. State PushT, the main job's config "
        "(H_o / H_p / H_a = 2 / 16 / 8, Euler-10, w = 5), its last checkpoint per training seed; cells: mean ± std "
        "over training seeds, through LeRobot's eval loop.",
        "",
    ]
    if guided:
        lines += [
            "#### Guided RTC (the main job's checkpoints)",
            "",
            "RTC samples the new chunk with Real-Time Chunking's inpainting guidance towards the leftover (the d "
            "actions that run meanwhile weighted fully, then LeRobot's LINEAR ramp over the leftover; maximum "
            "guidance weight 10: LeRobot's `RTCConfig` defaults, not tuned).",
            "",
            *results_lines(guided),
            *validation_lines(ctx, folder / "validation"),
        ]
    validation = validation_lines(
        ctx,
        folder / "replacement" / "validation",
        " `--rtc-inpainting replacement --rtc-schedule S` for the replacement rows), every mode on the same "
        "checkpoint; where the schedule was chosen:",
    )
    test_range, main_job = [], []
    replaced_runs = _runs(ctx, folder / "replacement")
    if replaced_runs:
        schedule = "/".join(sorted({r["rtc"]["prefix_attention_schedule"] for r in replaced_runs}))
        chosen_on = {
            run_folder(r["checkpoint"])
            for r in read_json_files(folder / "replacement" / "validation")
            if r.get("benchmark") == "inference_delay"
        }
        reused = sorted(chosen_on & {run_folder(r["checkpoint"]) for r in replaced_runs})
        test_range = [
            f"On the test range, the schedule chosen on the validation range below ({schedule}"
            + (f"; `{'`, `'.join(reused)}` is the checkpoint it was chosen on, at other env seeds" if reused else "")
            + "), one checkpoint of the same recipe per training seed "
            f"(`--group replacement --rtc-inpainting replacement --rtc-schedule {schedule}`; 'RTC' rows: replacement):",
            "",
            *results_lines(replaced_runs),
        ]
    main_job_runs = _runs(ctx, folder / "replacement" / "main_job")
    if main_job_runs:  # the same setting on the one-sentence main job's own checkpoints
        main_job = [
            "On the main job's own checkpoints (one sentence, `configs/pusht_state_cpu.json`; `--group "
            "replacement/main_job`), test range, the same setting:",
            "",
            *results_lines(main_job_runs),
        ]
    replaced = [*test_range, *main_job, *validation]
    if replaced:
        lines += [
            "#### RTC by replacement",
            "",
            "`--policy.rtc_inpainting=replacement`: the prefix moved on the straight path from its noise to the "
            "leftover instead of guided towards it (no guidance weight; ZEROS: only the d actions that run meanwhile, "
            "LINEAR: then LeRobot's ramp over the leftover). The checkpoints are the main job's config trained with "
            "the PushT paraphrase table (`para_std_seed<S>`, their own sentence at w = 5; the main job's "
            "checkpoints were not at hand when the method was written). Choice rule, fixed before the run: the "
            "replacement schedule with the higher mean success over d = 2 and d = 4.",
            "",
            *replaced,
        ]
    if prefixed:
        max_delays = sorted({r["policy_config"]["rtc_prefix_max_delay"] for r in prefixed})
        lines += [
            "#### RTC by action conditioning",
            "",
            "The main job's recipe trained with `--policy.rtc_prefix_max_delay="
            + "/".join(map(str, max_delays))
            + "` (each training window's first d executable actions, d uniform up to that, given as inputs and "
            "left out of the loss; `python benchmarks/main_job.py --seed S --recipe prefix4 --train-flags "
            '"--policy.rtc_prefix_max_delay=4"`): RTC conditions the new chunk on the d leftover actions that run '
            "meanwhile, naive switching and d = 0 use the same checkpoint without a prefix.",
            "",
            *results_lines(prefixed),
            *validation_lines(ctx, folder / "action_prefix" / "validation"),
        ]
    lines += [
        "Command: `python benchmarks/inference_delay.py --checkpoint <run>/checkpoints/last/pretrained_model "
        "--name state_seed<S>` (the checkpoint: `tcfmp-train --config_path=configs/pusht_state_cpu.json --seed=S`; "
        "with `--group action_prefix` for the action-conditioned runs).",
        "",
    ]
    return lines
