"""The instruction guard: is an instruction close to one the policy was trained on?

A policy conditioned on a frozen sentence embedding does something arbitrary for an instruction whose
embedding lies far from those it saw in training (issue 45: two paraphrases of the PushT instruction gave
0 % success, silently). The guard compares an instruction's embedding with the stored embeddings of the
training instructions (cosine similarity; embeddings are unit-norm) once per distinct instruction and, below
the threshold, warns naming the nearest known instruction (`warn`), raises (`strict`) or does nothing (`off`).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass

import torch
from torch import Tensor

GUARD_MODES = ("warn", "strict", "off")

logger = logging.getLogger("lerobot_tcfmp.instructions")


class UnknownInstructionError(ValueError):
    """An instruction far from every instruction the policy was trained on (`instruction_guard=strict`)."""


@dataclass(frozen=True)
class Verdict:
    """How an instruction compares with the known ones."""

    instruction: str
    nearest: str
    similarity: float
    known: bool

    def message(self, threshold: float) -> str:
        return (
            f"Instruction {self.instruction!r} is unlike every instruction this policy was trained on: the nearest "
            f"is {self.nearest!r} (cosine similarity {self.similarity:.2f}, below instruction_guard_threshold="
            f"{threshold:.2f}), so the policy may do something arbitrary. Use an instruction it knows "
            "(config.known_instructions), train with paraphrases (--policy.instruction_paraphrases=FILE), or "
            "silence this with --policy.instruction_guard=off."
        )


def nearest_known(embeddings: Tensor, known_embeddings: Tensor) -> tuple[Tensor, Tensor]:
    """Cosine similarity to the nearest known instruction and its index, (B,) and (B,), for (B, D) and (N, D)."""
    a = torch.nn.functional.normalize(embeddings.float(), dim=-1)
    b = torch.nn.functional.normalize(known_embeddings.float(), dim=-1)
    return (a @ b.T).max(dim=-1)


class InstructionGuard:
    """Checks each distinct instruction once (`check`); later calls with it cost a dict lookup.

    Args:
        known: the training instructions, in the order of `known_embeddings` (N, D).
        threshold: the lowest cosine similarity to a known instruction that counts as known.
        mode: "warn" (log a warning), "strict" (raise `UnknownInstructionError`) or "off".
    """

    def __init__(self, known: Sequence[str], known_embeddings: Tensor, threshold: float, mode: str = "warn"):
        if mode not in GUARD_MODES:
            raise ValueError(f"instruction_guard must be one of {GUARD_MODES}, got {mode!r}.")
        if len(known) != len(known_embeddings):
            raise ValueError(f"{len(known)} known instructions but {len(known_embeddings)} embeddings.")
        self.known = list(known)
        self.known_embeddings = known_embeddings
        self.threshold = threshold
        self.mode = mode
        self.verdicts: dict[str, Verdict] = {}

    def judge(self, texts: Sequence[str], embeddings: Tensor) -> list[Verdict]:
        """The verdict of each instruction (B strings, their (B, D) embeddings)."""
        sims, idx = nearest_known(embeddings, self.known_embeddings.to(embeddings.device))
        return [
            Verdict(t, self.known[i], s, s >= self.threshold)
            for t, s, i in zip(texts, sims.tolist(), idx.tolist(), strict=True)
        ]

    def check(self, texts: Sequence[str], embeddings: Tensor) -> None:
        """Warn about or refuse instructions never judged before that are not known; empty ones are skipped
        (the explicit null condition)."""
        if self.mode == "off":
            return
        new = [(i, t) for i, t in enumerate(texts) if t and t not in self.verdicts]
        if not new:
            return
        rows = torch.tensor([i for i, _ in new], device=embeddings.device)
        for verdict in self.judge([t for _, t in new], embeddings[rows]):
            if verdict.instruction in self.verdicts:  # the same string twice in one batch
                continue
            if not verdict.known and self.mode == "strict":
                raise UnknownInstructionError(verdict.message(self.threshold))
            self.verdicts[verdict.instruction] = verdict
            if not verdict.known:
                logger.warning(verdict.message(self.threshold))
