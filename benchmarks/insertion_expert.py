"""Benchmark of the bimanual insertion env and its scripted expert.

Measures expert success per noise level over seeded episodes, env steps/s with and without
camera images, and the time to record demonstration datasets; writes a markdown table.

    python benchmarks/insertion_expert.py            # ~5 minutes on 2 CPU cores
"""

from __future__ import annotations

import offline_env  # noqa: F401  (first: offline, no wandb, quiet tqdm)

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

import lerobot_tcfmp.envs  # noqa: F401  (sets MUJOCO_GL before mujoco is imported)
from lerobot_tcfmp.benchmarking.provenance import machine_info
from lerobot_tcfmp.data.insertion_demos import generate
from lerobot_tcfmp.envs.bimanual_insertion.env import BimanualInsertionEnv
from lerobot_tcfmp.envs.bimanual_insertion.expert import InsertionExpert


def expert_success(noise: str, seeds: int, max_steps: int = 300) -> dict:
    env = BimanualInsertionEnv(obs_type="state", noise=noise)
    expert = InsertionExpert()
    succ, lengths, t0 = 0, [], time.perf_counter()
    for seed in range(seeds):
        env.reset(seed=seed)
        expert.reset()
        info, n = {}, 0
        while n < max_steps:
            _, _, terminated, truncated, info = env.step(env.clip_action(expert.act(env)))
            n += 1
            if terminated or truncated:
                break
        succ += bool(info.get("is_success"))
        lengths.append(n)
    env.close()
    return {"success": succ, "n": seeds, "mean_len": float(np.mean(lengths)), "s": time.perf_counter() - t0}


def steps_per_second(n_steps: int, **env_kwargs) -> float:
    env = BimanualInsertionEnv(**env_kwargs)
    expert = InsertionExpert()
    env.reset(seed=0)
    env.step(expert.act(env))  # renderer creation outside the timing
    done, t0, seed = 0, time.perf_counter(), 0
    while done < n_steps:
        _, _, terminated, truncated, _ = env.step(expert.act(env))
        done += 1
        if terminated or truncated:
            seed += 1
            env.reset(seed=seed)
            expert.reset()
    rate = n_steps / (time.perf_counter() - t0)
    env.close()
    return rate


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=100)
    p.add_argument("--steps", type=int, default=500, help="steps for the steps/s measurements")
    p.add_argument("--gen-episodes", type=int, default=200, help="state-only episodes to record")
    p.add_argument("--gen-image-episodes", type=int, default=20, help="episodes to record with images")
    p.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "insertion_expert.md")
    args = p.parse_args()

    rows = []
    for noise in ("none", "low", "high"):
        r = expert_success(noise, args.seeds)
        rows.append(r | {"noise": noise})
        print(f"expert {noise}: {r['success']}/{r['n']} in {r['s']:.1f} s")
    rates = {
        "state": steps_per_second(args.steps, obs_type="state"),
        "state + 1 camera (front, 96x96)": steps_per_second(args.steps, cameras=("front",)),
        "state + 3 cameras (96x96)": steps_per_second(args.steps),
    }
    print(rates)
    gens = []
    with tempfile.TemporaryDirectory() as tmp:
        for n, images in ((args.gen_episodes, False), (args.gen_image_episodes, True)):
            s = generate(
                Path(tmp) / f"ds_{images}",
                "local/bench",
                episodes=n,
                noise="low",
                images=images,
                progress=False,
            )
            gens.append((n, images, s))
            print(f"generate {n} (images={images}): {s['seconds']:.1f} s, discarded {s['discarded']}")

    machine = machine_info("cpu")
    lines = [
        "# Bimanual insertion: scripted expert and env speed",
        "",
        f"Command: `python benchmarks/insertion_expert.py --seeds {args.seeds} --steps {args.steps} "
        f"--gen-episodes {args.gen_episodes} --gen-image-episodes {args.gen_image_episodes}`",
        f"Machine: {machine['cpu_model']}, {machine['cpu_cores']} CPU cores visible, "
        f"MUJOCO_GL={os.environ.get('MUJOCO_GL')}, {time.strftime('%Y-%m-%d')}.",
        "",
        "## Expert success (seeds 0..N-1, 300-step limit)",
        "",
        "| noise | success | mean episode length (steps) | wall time (s) |",
        "|---|---|---|---|",
        *(
            f"| {r['noise']} | {r['success']}/{r['n']} ({100 * r['success'] / r['n']:.0f}%) | "
            f"{r['mean_len']:.1f} | {r['s']:.1f} |"
            for r in rows
        ),
        "",
        "## Env steps per second (expert actions, one process)",
        "",
        "| observation | steps/s |",
        "|---|---|",
        *(f"| {k} | {v:.0f} |" for k, v in rates.items()),
        "",
        "## Recording demonstrations (noise low, `generate()` as `tcfmp-generate-insertion` runs it)",
        "",
        "| episodes kept | images | discarded | frames | wall time (s) |",
        "|---|---|---|---|---|",
        *(
            f"| {n} | {'3 cameras 96x96 PNG' if im else 'no'} | {s['discarded']} | {s['frames']} | {s['seconds']:.1f} |"
            for n, im, s in gens
        ),
        "",
    ]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
