"""Average the weights of several checkpoints of one run into a new pretrained_model folder (issue 14's
checkpoint-averaging diagnostic; `lerobot_tcfmp.benchmarking.checkpoint_average`).

    python benchmarks/checkpoint_average.py --out outputs/averaged/seed2_r2_4k-8k \\
        --checkpoints outputs/bench_runs/.../checkpoints/{004000,006000,008000}/pretrained_model
    python benchmarks/insertion_failures.py --checkpoint outputs/averaged/seed2_r2_4k-8k --name ...

The folder loads like any checkpoint (`lerobot-eval --policy.path=...`); its `averaged_from.json` lists the
inputs and `insertion_failures.py` copies that list into its result file.
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from lerobot_tcfmp.benchmarking.checkpoint_average import average_checkpoints


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--checkpoints", type=Path, nargs="+", required=True, help="pretrained_model folders, one run")
    p.add_argument("--out", type=Path, required=True, help="the averaged pretrained_model folder to write")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    try:
        out = average_checkpoints(args.checkpoints, args.out)
    except (FileNotFoundError, ValueError) as err:
        raise SystemExit(f"checkpoint_average: {err}") from None
    logging.info("averaged %d checkpoints -> %s", len(args.checkpoints), out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
