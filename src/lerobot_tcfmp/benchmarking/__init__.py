"""What the benchmark scripts in `benchmarks/` share, importable without touching `sys.path`.

- `provenance`: the checkout, machine and git commit a result file records;
- `runs`: a benchmark run's budget, `tcfmp-train` command and result file (train, then evaluate every
  checkpoint);
- `pusht`: the PushT comparison's methods, prompts, configs and gym-pusht evaluation (Table I);
- `insertion`: the insertion comparison's noise levels and normalised return (Table II).

Rolling a checkpoint out (LeRobot's own eval code) is `lerobot_tcfmp.rollout`, below this package.

The scripts run from the source checkout this package is installed from (`pip install -e .`): configs
and default output folders are found from `provenance.REPO_ROOT`. These modules import torch and
LeRobot's eval code only inside the functions that need them.
"""
