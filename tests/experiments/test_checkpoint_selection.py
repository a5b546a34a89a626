"""`checkpoint_selection.select_checkpoint`: which checkpoint of a finished run the insertion recipe rolls out
and reports, and the refusal to choose one by its success on the test seeds."""

import pytest
from checkpoint_selection import VALIDATION_START_SEED, reported_seeds, select_checkpoint


def _run(start_seed: int, successes: list[float], returns: list[float]) -> dict:
    seeds = list(range(start_seed, start_seed + 4))
    return {
        "eval": {"seeds": seeds},
        "checkpoints": [
            {"step": 1000 * (i + 1), "pc_success": s, "avg_sum_reward": r, "seeds": seeds}
            for i, (s, r) in enumerate(zip(successes, returns, strict=True))
        ],
    }


def test_last_step_and_best_on_validation_seeds():
    run = _run(VALIDATION_START_SEED, [20.0, 60.0, 24.0, 10.0], [-50.0, 10.0, -40.0, -60.0])
    assert select_checkpoint(run, "last")["step"] == 4000
    assert select_checkpoint(run, "3000")["step"] == 3000
    assert select_checkpoint(run, "best")["step"] == 2000
    # Ties on success go to the higher mean return, then to the later step.
    tie = _run(VALIDATION_START_SEED, [50.0, 50.0, 50.0], [5.0, 9.0, 9.0])
    assert select_checkpoint(tie, "best")["step"] == 3000


def test_best_refuses_a_run_evaluated_on_the_test_seeds():
    on_test = _run(reported_seeds().start + 50, [10.0, 90.0], [0.0, 0.0])
    with pytest.raises(ValueError, match="--eval-start-seed 200000"):
        select_checkpoint(on_test, "best")
    assert select_checkpoint(on_test, "last")["step"] == 2000  # a rule fixed in advance is fine there


def test_unknown_rules_and_steps_name_the_choices():
    run = _run(VALIDATION_START_SEED, [1.0, 2.0], [0.0, 0.0])
    with pytest.raises(ValueError, match="last, best or a step number"):
        select_checkpoint(run, "median")
    with pytest.raises(ValueError, match=r"checkpoints at \[1000, 2000\]"):
        select_checkpoint(run, "1500")
    with pytest.raises(ValueError, match="no evaluated checkpoints"):
        select_checkpoint({"checkpoints": []}, "last")
