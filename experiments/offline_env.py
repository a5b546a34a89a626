"""The benchmarks' offline environment (`benchmarks/offline_env.py`), for the experiment scripts: import it first."""

import runpy
from pathlib import Path

runpy.run_path(str(Path(__file__).resolve().parents[1] / "benchmarks" / "offline_env.py"))
