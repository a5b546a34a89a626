import logging

import pytest
import torch

from lerobot_tcfmp.instructions.guard import InstructionGuard, UnknownInstructionError, nearest_known

KNOWN = ["push the block", "move the block"]
E = torch.eye(4)


def test_nearest_known_is_cosine_similarity():
    sims, idx = nearest_known(torch.tensor([[2.0, 0, 0, 0], [1.0, 1.0, 0, 0], [0, 0, 1.0, 0]]), E[:2])
    assert idx[0] == 0
    assert torch.allclose(sims, torch.tensor([1.0, 2**-0.5, 0.0]))


def test_warns_once_per_unknown_instruction_naming_the_nearest(caplog):
    guard = InstructionGuard(KNOWN, E[:2], threshold=0.5)
    far = torch.tensor([[0.3, 0.0, 1.0, 0.0]])
    with caplog.at_level(logging.WARNING, logger="lerobot_tcfmp.instructions"):
        guard.check(["open the door"], far)
        guard.check(["open the door"], far)
        guard.check(["push the block"], E[:1])
        guard.check([""], far)  # the explicit null condition is not judged
    warnings = [r.getMessage() for r in caplog.records]
    assert len(warnings) == 1
    assert "'open the door'" in warnings[0] and "nearest is 'push the block'" in warnings[0]
    assert "instruction_guard=off" in warnings[0]
    assert guard.verdicts["push the block"].known and not guard.verdicts["open the door"].known


def test_strict_raises_and_off_is_silent(caplog):
    far = torch.tensor([[0.0, 0.0, 1.0, 0.0]])
    with pytest.raises(UnknownInstructionError, match="unlike every instruction"):
        InstructionGuard(KNOWN, E[:2], 0.5, "strict").check(["fold the towel"], far)
    with caplog.at_level(logging.WARNING):
        InstructionGuard(KNOWN, E[:2], 0.5, "off").check(["fold the towel"], far)
    assert not caplog.records


def test_threshold_is_inclusive():
    emb = torch.tensor([[1.0, 1.0, 0.0, 0.0]])  # cosine 0.7071 to both
    assert InstructionGuard(KNOWN, E[:2], 0.70).judge(["x"], emb)[0].known
    assert not InstructionGuard(KNOWN, E[:2], 0.71).judge(["x"], emb)[0].known


def test_bad_mode_and_lengths_are_refused():
    with pytest.raises(ValueError, match="instruction_guard must be one of"):
        InstructionGuard(KNOWN, E[:2], 0.5, "loud")
    with pytest.raises(ValueError, match="2 known instructions but 3"):
        InstructionGuard(KNOWN, E[:3], 0.5)
