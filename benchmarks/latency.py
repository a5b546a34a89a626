"""Per-chunk inference latency and training throughput: TC-FMP vs FMP vs SFP vs LeRobot's Diffusion Policy.

One machine, one run, batch 1, PushT image observation (96 x 96 RGB + 2-D agent position, H_o = 2,
H_p = 16, H_a = 8). For each policy/solver/step count: median and p90 wall time of
`predict_action_chunk` over `--chunks` chunks after `--warmup` warm-up chunks, the number of
velocity/denoiser network passes per chunk (counted with a forward hook) and the batch of each pass,
and the ratio to Diffusion Policy DDPM-100 measured in the same run. Streaming Flow Policy (MLP
velocity, 1 pass per streamed action, `SFP_HIDDEN` widths) at our size only: it has no U-Net to size
like LeRobot's. TC-FMP's default step count (3) is timed at our size only. Training throughput (samples/s)
of TC-FMP and Diffusion Policy at equal U-Net widths, batch 64 by default.

    python benchmarks/latency.py                  # full run -> benchmarks/results/latency.{json,md}
    python benchmarks/latency.py --quick --out /tmp/lat   # tiny, for the tests
    python benchmarks/latency.py --name few_pass_state --checkpoints teacher=T/pretrained_model \
        'teacher Euler-2 jump=T/pretrained_model@num_inference_steps=2,time_grid=jump,time_grid_jump=0.9' \
        student=S/pretrained_model       # trained checkpoints, ratio to the first
"""

import offline_env  # noqa: F401  (first: offline, no wandb, quiet tqdm)

import argparse
import dataclasses
import json
import logging
import statistics
import time
from pathlib import Path

import torch

from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.policies.diffusion.configuration_diffusion import DiffusionConfig
from lerobot.policies.diffusion.modeling_diffusion import DiffusionPolicy

from lerobot_tcfmp.benchmarking.provenance import git_info, machine_info
from lerobot_tcfmp.benchmarking.pusht import PROMPTS, SFP_HIDDEN_DIMS
from lerobot_tcfmp.files import write_json_atomic
from lerobot_tcfmp.sfp.configuration_sfp import SFPConfig
from lerobot_tcfmp.sfp.modeling_sfp import SFPPolicy
from lerobot_tcfmp.tcfmp.configuration_tcfmp import TCFMPConfig
from lerobot_tcfmp.tcfmp.modeling_tcfmp import TCFMPPolicy

PROMPT = PROMPTS["tcfmp_p4"]
OURS = (72, 144, 288)  # TCFMPConfig's default widths
LEROBOT = (512, 1024, 2048)  # LeRobot's DiffusionConfig default widths
SFP_HIDDEN = tuple(SFP_HIDDEN_DIMS)  # the PushT comparison's SFP widths


def features(image_hw: int):
    inputs = {
        "observation.image": PolicyFeature(FeatureType.VISUAL, (3, image_hw, image_hw)),
        "observation.state": PolicyFeature(FeatureType.STATE, (2,)),
    }
    return inputs, {"action": PolicyFeature(FeatureType.ACTION, (2,))}


def make_diffusion(down_dims, scheduler: str, steps: int, image_hw: int, crop: int) -> DiffusionPolicy:
    inputs, outputs = features(image_hw)
    cfg = DiffusionConfig(
        input_features=inputs,
        output_features=outputs,
        device="cpu",
        push_to_hub=False,
        horizon=16,
        n_action_steps=8,
        n_obs_steps=2,
        crop_shape=(crop, crop),
        pretrained_backbone_weights=None,
        use_group_norm=True,
        use_separate_rgb_encoder_per_camera=False,
        down_dims=tuple(down_dims),
        noise_scheduler_type=scheduler,
        num_inference_steps=steps,
    )
    return DiffusionPolicy(cfg)


def make_tcfmp(down_dims, image_hw: int, crop: int, **overrides) -> TCFMPPolicy:
    inputs, outputs = features(image_hw)
    cfg = TCFMPConfig(
        input_features=inputs,
        output_features=outputs,
        device="cpu",
        push_to_hub=False,
        down_dims=tuple(down_dims),
        crop_shape=(crop, crop),
        **overrides,
    )
    return TCFMPPolicy(cfg)


def make_sfp(hidden_dims, image_hw: int, crop: int) -> SFPPolicy:
    inputs, outputs = features(image_hw)
    cfg = SFPConfig(
        input_features=inputs,
        output_features=outputs,
        device="cpu",
        push_to_hub=False,
        hidden_dims=tuple(hidden_dims),
        crop_shape=(crop, crop),
    )
    return SFPPolicy(cfg)


def count_passes(module: torch.nn.Module):
    """Attach a forward hook; returns the list that receives the batch size of every pass."""
    sizes: list[int] = []
    module.register_forward_hook(lambda m, args, out: sizes.append(int(args[0].shape[0])))
    return sizes


def time_chunks(policy, net: torch.nn.Module, batch: dict, n: int, warmup: int) -> dict:
    policy.eval()
    sizes = count_passes(net)
    with torch.inference_mode():
        for _ in range(warmup):
            policy.predict_action_chunk(batch)
        sizes.clear()
        times = []
        for _ in range(n):
            t0 = time.perf_counter()
            policy.predict_action_chunk(batch)
            times.append(time.perf_counter() - t0)
    times_ms = sorted(1000 * t for t in times)
    return {
        "chunks": n,
        "median_ms": statistics.median(times_ms),
        "p90_ms": times_ms[min(len(times_ms) - 1, int(round(0.9 * (len(times_ms) - 1))))],
        "passes_per_chunk": len(sizes) / n,
        "batch_per_pass": max(sizes) if sizes else 0,
    }


def training_throughput(policy, batch_size: int, image_hw: int, steps: int) -> float:
    policy.train()
    opt = torch.optim.AdamW(policy.parameters(), lr=1e-4)
    b = {
        "observation.image": torch.rand(batch_size, 2, 3, image_hw, image_hw),
        "observation.state": torch.rand(batch_size, 2, 2),
        "action": torch.rand(batch_size, 16, 2) * 2 - 1,
        "action_is_pad": torch.zeros(batch_size, 16, dtype=torch.bool),
        "task": [PROMPT] * batch_size,
    }
    times = []
    for i in range(steps + 1):  # the first step is warm-up
        t0 = time.perf_counter()
        loss, _ = policy.forward(b)
        opt.zero_grad()
        loss.backward()
        opt.step()
        if i > 0:
            times.append(time.perf_counter() - t0)
    return batch_size / statistics.median(times)


def machine() -> dict:
    """`machine_info` with torch's thread count (the timings depend on it)."""
    return {**machine_info("cpu"), "torch_threads": torch.get_num_threads()}


def run_default(args) -> dict:
    """Only TC-FMP at its shipped defaults (PushT image config: TCFMPConfig's solver and steps, w = 3, batched CFG)."""
    hw, crop = 96, 84
    policy = make_tcfmp(OURS, hw, crop)
    cfg = policy.config
    obs = {"observation.image": torch.rand(1, 2, 3, hw, hw), "observation.state": torch.rand(1, 2, 2), "task": [PROMPT]}
    torch.manual_seed(0)
    r = time_chunks(policy, policy.model.velocity_net, obs, args.chunks, args.warmup)
    r.update(
        name=f"TC-FMP defaults ({cfg.solver}-{cfg.num_inference_steps}, w={cfg.guidance_scale}, "
        f"batched CFG={cfg.batched_cfg})",
        size="ours",
        down_dims=list(OURS),
        params_M=round(sum(p.numel() for p in policy.parameters()) / 1e6, 2),
        velocity_net_params_M=round(sum(p.numel() for p in policy.model.velocity_net.parameters()) / 1e6, 2),
    )
    sps = training_throughput(make_tcfmp(OURS, hw, crop), args.train_batch, hw, steps=args.train_steps)
    return {
        "machine": machine(),
        "git": git_info(),
        "row": r,
        "training": {"batch_size": args.train_batch, "samples_per_s": sps, "step_s": args.train_batch / sps},
        "command": "python benchmarks/latency.py --default-only",
    }


def run(args) -> dict:
    hw, crop = (32, 28) if args.quick else (96, 84)
    sizes = {"tiny": (16, 32)} if args.quick else {"ours": OURS, "lerobot": LEROBOT}
    # 3: the paper's Heun-3; 10: TCFMPConfig's default Euler-10
    steps_by_size = {"tiny": [1, 2], "ours": [1, 2, 3, 5, 10], "lerobot": [1, 2, 5, 10]}
    n, warmup = (2, 1) if args.quick else (args.chunks, args.warmup)
    obs = {"observation.image": torch.rand(1, 2, 3, hw, hw), "observation.state": torch.rand(1, 2, 2), "task": [PROMPT]}
    rows = []

    def add(name, method, size, solver, steps, policy, net, n_chunks=None, widths=None):
        if n_chunks is None:
            n_chunks = args.lerobot_chunks if size == "lerobot" and not args.quick else n
        torch.manual_seed(0)
        r = time_chunks(policy, net, obs, n_chunks, warmup)
        r.update(
            name=name,
            method=method,
            size=size,
            down_dims=list(widths or sizes[size]),
            solver=solver,
            steps=steps,
            params_M=round(sum(p.numel() for p in policy.parameters()) / 1e6, 2),
        )
        rows.append(r)
        logging.info(
            "%-34s %-7s %6.1f ms median, %6.1f ms p90, %5.1f passes (batch %d)",
            name,
            size,
            r["median_ms"],
            r["p90_ms"],
            r["passes_per_chunk"],
            r["batch_per_pass"],
        )

    for size, dims in sizes.items():
        steps_list = steps_by_size[size]
        for sched, steps in (("DDPM", 100), ("DDIM", 10)):
            dp = make_diffusion(dims, sched, steps, hw, crop)
            slow = args.slow_chunks if (steps == 100 and size == "lerobot") else None
            add(f"Diffusion Policy {sched}-{steps}", "diffusion", size, sched, steps, dp, dp.diffusion.unet, slow)
        for steps in steps_list:
            fmp = make_tcfmp(
                dims, hw, crop, use_text=False, cfg_drop_prob=0.0, solver="euler", num_inference_steps=steps
            )
            add(f"FMP Euler-{steps}", "fmp", size, "euler", steps, fmp, fmp.model.velocity_net)
        for steps in steps_list:
            for batched in (True, False):
                tc = make_tcfmp(dims, hw, crop, solver="heun", num_inference_steps=steps, batched_cfg=batched)
                add(
                    f"TC-FMP Heun-{steps} CFG {'batched' if batched else 'two-pass'}",
                    "tcfmp",
                    size,
                    "heun",
                    steps,
                    tc,
                    tc.model.velocity_net,
                )
        for steps in steps_list:  # the default sampler family (Euler with batched CFG) at every step count
            tc = make_tcfmp(dims, hw, crop, solver="euler", num_inference_steps=steps)
            add(f"TC-FMP Euler-{steps} CFG batched", "tcfmp", size, "euler", steps, tc, tc.model.velocity_net)
        if size != "lerobot":
            hidden = (16, 16) if args.quick else SFP_HIDDEN
            sfp = make_sfp(hidden, hw, crop)
            add(
                f"SFP Euler-{sfp.config.n_action_steps} (1 pass per streamed action)",
                "sfp",
                size,
                "euler",
                sfp.config.n_action_steps,
                sfp,
                sfp.model.velocity_net,
                widths=hidden,
            )
        ref = next(r for r in rows if r["size"] == size and r["name"] == "Diffusion Policy DDPM-100")
        for r in rows:
            if r["size"] == size:
                r["ratio_to_ddpm100"] = r["median_ms"] / ref["median_ms"]

    train_rows = []
    train_dims = sizes["tiny"] if args.quick else OURS
    bs = 4 if args.quick else args.train_batch
    for method, policy in (
        ("tcfmp", make_tcfmp(train_dims, hw, crop)),
        ("diffusion", make_diffusion(train_dims, "DDPM", 100, hw, crop)),
    ):
        sps = training_throughput(policy, bs, hw, steps=2 if args.quick else args.train_steps)
        train_rows.append(
            {
                "method": method,
                "down_dims": list(train_dims),
                "batch_size": bs,
                "samples_per_s": sps,
                "step_s": bs / sps,
            }
        )
        logging.info("train %-9s %s batch %d: %.1f samples/s (%.2f s/step)", method, train_dims, bs, sps, bs / sps)
    return {
        "machine": machine(),
        "git": git_info(),
        "quick": args.quick,
        "image_hw": hw,
        "crop": crop,
        "rows": rows,
        "training": train_rows,
        "command": "python benchmarks/latency.py" + (" --quick" if args.quick else ""),
    }


def parse_checkpoint_spec(spec: str) -> tuple[str, Path, dict]:
    """ "LABEL=PATH" or "LABEL=PATH@field=value,field=value" (sampler fields replaced for the timing) ->
    (label, path, overrides); ValueError naming the form."""
    label, sep, rest = spec.partition("=")
    if not sep or not label or not rest:
        raise ValueError(f"--checkpoints takes LABEL=PATH[@field=value,...], got {spec!r}.")
    path, _, fields = rest.partition("@")
    overrides = {}
    for item in filter(None, fields.split(",")):
        key, eq, value = item.partition("=")
        if not eq:
            raise ValueError(f"--checkpoints: {item!r} in {spec!r} is no field=value.")
        try:
            overrides[key] = json.loads(value)  # numbers, true/false, null
        except json.JSONDecodeError:
            overrides[key] = value  # a name, e.g. time_grid=jump
    return label, Path(path), overrides


def checkpoint_inputs(config) -> dict:
    """A batch-1 observation of the checkpoint's input features (random values, normalised scale) and its first
    known instruction."""
    s = config.n_obs_steps
    batch = {key: torch.rand(1, s, *ft.shape) for key, ft in config.input_features.items()}
    if getattr(config, "use_text", False):
        known = getattr(config, "known_instructions", None) or [config.instruction or PROMPT]
        batch["task"] = [known[0]]
    return batch


def run_checkpoints(args) -> dict:
    """Each `--checkpoints` entry timed at batch 1 as `run` times its rows; ratio to the first entry."""
    rows = []
    for spec in args.checkpoints:
        label, path, overrides = parse_checkpoint_spec(spec)
        config = TCFMPConfig.from_pretrained(path)
        fields = {f.name for f in dataclasses.fields(config)}
        unknown = sorted(set(overrides) - fields)
        if unknown:
            raise SystemExit(f"--checkpoints {spec!r}: {unknown} are no TCFMPConfig fields.")
        for key, value in overrides.items():
            setattr(config, key, value)
        policy = TCFMPPolicy.from_pretrained(path, config=config)
        torch.manual_seed(0)
        net = policy.inference_model.velocity_net  # the EMA copy when the checkpoint has one: what samples
        r = time_chunks(policy, net, checkpoint_inputs(config), args.chunks, args.warmup)
        r.update(
            name=label,
            checkpoint=str(path),
            overrides=overrides,
            sampler=f"{config.solver}-{config.num_inference_steps}, w={config.guidance_scale:g}, "
            f"grid {config.time_grid}",
            inputs=sorted(config.input_features),
            params_M=round(sum(p.numel() for p in policy.inference_model.parameters()) / 1e6, 2),
        )
        rows.append(r)
        logging.info("%-40s %5.2f passes, median %.1f ms", label, r["passes_per_chunk"], r["median_ms"])
    for r in rows:
        r["ratio_to_first"] = r["median_ms"] / rows[0]["median_ms"]
    return {
        "machine": machine(),
        "git": git_info(),
        "rows": rows,
        "command": "python benchmarks/latency.py --checkpoints " + " ".join(f"'{c}'" for c in args.checkpoints),
    }


def checkpoints_markdown(result: dict) -> str:
    m = result["machine"]
    lines = [
        f"Machine: {m['cpu_model']}, {m['cpu_cores']} cores, torch {m['torch']} ({m['torch_threads']} threads), "
        f"commit {str(result['git']['commit'])[:10]}. Command: `{result['command']}`.",
        "",
        "| checkpoint | sampler | passes/chunk | batch/pass | median ms | p90 ms | x first row |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in result["rows"]:
        lines.append(
            f"| {r['name']} | {r['sampler']} | {r['passes_per_chunk']:g} | {r['batch_per_pass']} | "
            f"{r['median_ms']:.2f} | {r['p90_ms']:.2f} | {r['ratio_to_first']:.3f} |"
        )
    return "\n".join(lines) + "\n"


def to_markdown(result: dict) -> str:
    m = result["machine"]
    lines = [
        f"Machine: {m['cpu_model']}, {m['cpu_cores']} cores, torch {m['torch']} "
        f"({m['torch_threads']} threads), commit {str(result['git']['commit'])[:10]}. "
        f"Command: `{result['command']}`.",
        "",
        "| policy | size | params (M) | passes/chunk | batch/pass | median ms | p90 ms | chunks | x DDPM-100 |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in result["rows"]:
        lines.append(
            f"| {r['name']} | {r['size']} {tuple(r['down_dims'])} | {r['params_M']} | "
            f"{r['passes_per_chunk']:g} | {r['batch_per_pass']} | {r['median_ms']:.1f} | "
            f"{r['p90_ms']:.1f} | {r['chunks']} | {r['ratio_to_ddpm100']:.4f} |"
        )
    lines += ["", "| training | U-Net widths | batch | samples/s | s/step |", "|---|---|---|---|---|"]
    for t in result["training"]:
        lines.append(
            f"| {t['method']} | {tuple(t['down_dims'])} | {t['batch_size']} | {t['samples_per_s']:.1f} | "
            f"{t['step_s']:.2f} |"
        )
    return "\n".join(lines) + "\n"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "results")
    parser.add_argument("--quick", action="store_true", help="tiny sizes and counts (for the tests)")
    parser.add_argument("--chunks", type=int, default=50, help="timed chunks per configuration")
    parser.add_argument(
        "--slow-chunks",
        type=int,
        default=50,
        help="timed chunks for DDPM-100 at LeRobot's size (8-9 s a chunk on 2 CPU cores)",
    )
    parser.add_argument(
        "--lerobot-chunks", type=int, default=50, help="timed chunks for the other configurations at LeRobot's size"
    )
    parser.add_argument("--warmup", type=int, default=3)
    parser.add_argument("--train-batch", type=int, default=64)
    parser.add_argument("--train-steps", type=int, default=5)
    parser.add_argument(
        "--default-only", action="store_true", help="only TC-FMP at its default config -> latency_default.json"
    )
    parser.add_argument(
        "--checkpoints",
        nargs="+",
        default=None,
        help="time trained TC-FMP checkpoints instead: LABEL=PATH[@field=value,...] (e.g. a teacher and its "
        "distilled student) -> latency_checkpoints.{json,md}, `--name` naming the pair",
    )
    parser.add_argument("--name", default="latency_checkpoints", help="with --checkpoints: the result files' name")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s", force=True)
    if args.checkpoints:
        for spec in args.checkpoints:
            try:
                parse_checkpoint_spec(spec)
            except ValueError as e:
                parser.error(str(e))
        result = run_checkpoints(args)
        write_json_atomic(args.out / f"{args.name}.json", result)
        (args.out / f"{args.name}.md").write_text(checkpoints_markdown(result))
        return result
    if args.default_only:
        result = run_default(args)
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "latency_default.json").write_text(json.dumps(result, indent=2))
        logging.info("%s", json.dumps(result["row"]))
        logging.info("training at batch %d: %.2f s/step", args.train_batch, result["training"]["step_s"])
        return result
    result = run(args)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "latency.json").write_text(json.dumps(result, indent=2))
    (args.out / "latency.md").write_text(to_markdown(result))
    logging.info("Wrote %s", args.out / "latency.json")
    return result


if __name__ == "__main__":
    main()
