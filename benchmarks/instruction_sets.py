"""The committed instruction sets of issue 45 (`benchmarks/instructions/<name>.json`): which exist, what each is for.

`validation` chooses settings (guidance scales, the task map); the `test*` sets are evaluation only, each
written before any change judged on it: `test` before any paraphrase training, `test_v2` after test's failures
were read, `test_v3` after test_v2's, `test_v4` after test_v3's (both in session 36), `test_v5` after test_v4's
with the guard's threshold already chosen (session 37; 24 standard PushT paraphrases). Each holds `pusht`
(standard PushT paraphrases), `two_goal` ({goal: paraphrases}) and `unrelated` (sentences the guard must fire
on). The guard's threshold is chosen on `GUARD_CHOICE_SETS`, the sets read by then, and its rates are reported
on the others; the task map and the policies have not changed since test.json was written, so their results
are held out on every test set.
"""

from __future__ import annotations

import json

from lerobot_tcfmp.benchmarking.provenance import REPO_ROOT

FOLDER = REPO_ROOT / "benchmarks" / "instructions"
VALIDATION = "validation"
TEST_SETS = ("test", "test_v2", "test_v3", "test_v4", "test_v5")
# the sets pooled to choose the guard's threshold (session 36); its rates are held out on the rest of TEST_SETS
GUARD_CHOICE_SETS = (VALIDATION, "test", "test_v2", "test_v3")
NAMES = (*TEST_SETS, VALIDATION)
WRITTEN_AFTER = {
    "test_v2": "test.json's failures were read",
    "test_v3": "test_v2.json's failures were read",
    "test_v4": "test_v3.json's failures were read",
    "test_v5": "test_v4.json's failures were read and the guard's threshold chosen",
}


def load(name: str) -> dict:
    """The whole set `benchmarks/instructions/<name>.json`."""
    if name not in NAMES:
        raise ValueError(f"Unknown instruction set {name!r}; the sets are {NAMES}.")
    return json.loads((FOLDER / f"{name}.json").read_text())


def help_text() -> str:
    """For an argparse `--set` option."""
    later = "; ".join(f"{n}: evaluation only, written after {why}" for n, why in WRITTEN_AFTER.items())
    return f"instruction set, benchmarks/instructions/<set>.json (default test: evaluation only; {later})"
