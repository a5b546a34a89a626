"""BENCHMARKS.md's section on the CPU image recipe (issue 43): the training-step profile
(`<results>/image_recipe/profile/*.json`, `benchmarks/train_step_profile.py`) and the image main job
(`<results>/image_recipe/main_job/<recipe>/seed<S>.json`, `benchmarks/main_job.py --mode image`).
Registered with `report_sections`."""

from __future__ import annotations

from pathlib import Path

from report_sections import Context, HeadlineRow, headline, section, seed_range
from report_stats import fmt_mean_std, read_json_files, spread

HEADING = "PushT main job (image, CPU)"
# The recipe of configs/pusht_image_cpu.json today (its result folder): the README's headline row reports it.
CURRENT_RECIPE = "cpu_w16_env1_16k"
COMPONENTS = (
    ("data_gather", "batch gather (uint8 in memory)"),
    ("preprocess", "normalisation"),
    ("text_embedding_cached", "text embedding (cached)"),
    ("encoder_forward_backward_ms", "image encoder, forward + backward"),
    ("unet_loss_forward_backward_ms", "U-Net + loss, forward + backward"),
    ("clip_and_optimiser", "gradient clipping + AdamW"),
    ("step_total", "step"),
)


def profile_lines(ctx: Context) -> list[str]:
    runs = [r for r in read_json_files(ctx.results / "image_recipe" / "profile") if ctx.include_quick or not r["quick"]]
    if not runs:
        return []
    ctx.use(runs)
    lines = []
    for r in runs:
        names = list(r["variants"])
        rows = []
        for key, label in COMPONENTS:
            values = []
            for name in names:
                v = r["variants"][name]
                values.append(v[key] if key.endswith("_ms") else v["median_ms"][key])
            rows.append(f"| {label} | " + " | ".join(f"{x:.1f}" for x in values) + " |")
        rows.append("| samples/s | " + " | ".join(f"{r['variants'][n]['samples_per_s']:.0f}" for n in names) + " |")
        rows.append(
            "| encoder parameters (M) | "
            + " | ".join(f"{r['variants'][n]['encoder_parameters'] / 1e6:.2f}" for n in names)
            + " |"
        )
        cmd = " ".join(a for i, a in enumerate(r["command"]) if "--out" not in (a, r["command"][i - 1] if i else ""))
        lines += [
            f"Training-step profile `{Path(r['_path']).name}` (`{cmd}`; {r['machine']['cpu_model']}, "
            f"{r['torch_threads']} threads, batch {r['batch_size']}, H_o = 2: {2 * r['batch_size']} images per step; "
            f"{r['data']}). Median ms per step; the encoder's share is the full step minus the same step with the "
            "observation features precomputed.",
            "",
            "| component | " + " | ".join(names) + " |",
            "|---|" + "---|" * len(names),
            *rows,
            "",
        ]
    return lines


def wall_minutes(run: dict) -> str:
    """A job's wall time in minutes, † when a note says why it is no clean measure (`wall_time_note`)."""
    if not run.get("wall_s"):
        return "not recorded"
    return f"{run['wall_s'] / 60:.1f}" + (" †" if run.get("wall_time_note") else "")


def main_job_lines(ctx: Context, validation: bool = False) -> list[str]:
    """The image main job's runs per recipe (`validation`: the runs on validation seeds that chose the recipe)."""
    root = ctx.results / "image_recipe" / ("validation/main_job" if validation else "main_job")
    if not root.is_dir():
        return []
    lines = []
    for recipe_dir in sorted(p for p in root.iterdir() if p.is_dir()):
        runs = sorted(read_json_files(recipe_dir), key=lambda r: r["seed"])
        if not runs:
            continue
        ctx.use(runs)
        rows = [
            f"| {r['seed']} | {r['pc_success']:.0f} | {r['avg_max_reward']:.3f} | {wall_minutes(r)} | "
            f"{r['eval_ep_s']:.2f} | {r['machine']['cpu_model']} |"
            for r in runs
        ]
        notes = [f"† Seed {r['seed']}, wall time: {r['wall_time_note']}" for r in runs if r.get("wall_time_note")]
        success = spread([r["pc_success"] for r in runs])
        reward = spread([r["avg_max_reward"] for r in runs])
        p = runs[0]["policy_config"]
        t = runs[0]["train_config"]
        command = runs[0].get("command", "MODE=image SEED=S bash examples/pusht_main.sh")
        command = command.replace(f"SEED={runs[0]['seed']}", "SEED=S")
        lines += [
            f"Recipe `{recipe_dir.name}` (`{command}`, "
            f"configs/pusht_image_cpu.json: ResNet-18 at width {p.get('vision_backbone_width', 64)} from scratch with "
            f"GroupNorm, crop "
            f"{p['crop_shape']}, U-Net {p['down_dims']}, {t['steps']} steps at batch {t['batch_size']}, lr "
            f"{p['optimizer_lr']:g}, {p['solver']}-{p['num_inference_steps']}, w = {p['guidance_scale']:g}"
            + (f", encoder supervised by the block's keypoints, weight {p['env_state_supervision_weight']:g}"
               if p.get("env_state_supervision_weight") else ", unsupervised encoder")
            + f"); lerobot-eval, {runs[0]['n_episodes']} episodes on env seeds "
            f"{seed_range(range(runs[0]['eval_start_seed'], runs[0]['eval_start_seed'] + runs[0]['n_episodes']))}"
            + (", the runs that chose the recipe. " if validation else
               ", never used to choose a setting of this recipe. ")
            + "Wall time: the whole job (conversion, training, evaluation) on 2 CPU cores.",
            "",
            "| training seed | success % | avg max reward | wall time (min) | eval s/episode | CPU |",
            "|---|---|---|---|---|---|",
            *rows,
            "",
            f"Over {len(runs)} training seed(s): success {fmt_mean_std(success)} %, avg max reward "
            f"{fmt_mean_std(reward, digits=3)}"
            + (f", wall time {' / '.join(wall_minutes(r) for r in runs)} min."
               if any(r.get("wall_s") for r in runs) else ".")
            + ("" if validation else
               " The issue's bar: 3 seeds, >= 50 % success and >= 0.90 average max reward in <= 60 min."),
            "",
            *(x for note in notes for x in (note, "")),
        ]  # fmt: skip
        curve = [
            f"| {r['seed']} | {c['step']} | {c['train_s'] / 60:.1f} | {c['pc_success']:.0f} | "
            f"{c['avg_max_reward']:.3f} |"
            for r in runs
            for c in r.get("learning_curve", [])
        ]
        if curve:
            lines += [
                "Learning curve: every saved checkpoint, the saved sampler, 100 episodes on the same env seeds, "
                "50 envs at a time (`--curve`).",
                "",
                "| training seed | step | training min | success % | avg max reward |",
                "|---|---|---|---|---|",
                *curve,
                "",
            ]
    return lines


@section(12, HEADING)
def image_recipe_section(ctx: Context) -> list[str]:
    validation = main_job_lines(ctx, validation=True)
    if validation:
        validation = ["**Validation runs** (choosing the recipe):", "", *validation]
    body = main_job_lines(ctx) + validation + profile_lines(ctx)
    if not body:
        return []
    intro = [
        "The image policy (96 x 96 RGB + agent position), the only PushT TC-FMP a robot can run (issue 43), sized for "
        "2 CPU cores: [docs/image_recipe.md](docs/image_recipe.md).",
        "",
    ]
    return intro + body


@headline(15)
def image_recipe_headline(ctx: Context) -> list[HeadlineRow]:
    runs = sorted(read_json_files(ctx.results / "image_recipe" / "main_job" / CURRENT_RECIPE), key=lambda r: r["seed"])
    if not runs:
        return []
    success = spread([r["pc_success"] for r in runs])
    reward = spread([r["avg_max_reward"] for r in runs])
    walls = [wall_minutes(r) for r in runs if r.get("wall_s")]
    first = runs[0]["eval_start_seed"]
    return [
        HeadlineRow(
            15,
            "PushT main job (image, CPU; encoder supervised by the block's keypoints in training)",
            f"{fmt_mean_std(success)} % success, avg max reward {fmt_mean_std(reward, digits=3)} "
            f"({len(runs)} training seed{'s' if len(runs) > 1 else ''}"
            + (f"; {' / '.join(walls)} min per job on 2 CPU cores" if walls else "")
            + ("; † the job shared or lost CPU time, see BENCHMARKS.md" if any("†" in w for w in walls) else "")
            + ")",
            f"100 episodes per seed, env seeds {seed_range(range(first, first + runs[0]['n_episodes']))}",
            "MODE=image SEED=S bash examples/pusht_main.sh",
            HEADING,
        )
    ]
