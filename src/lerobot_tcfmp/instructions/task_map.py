"""Which training task an instruction names: a classifier over the sentence embeddings of the phrasings the
policy was trained on (`config.instruction_mapping="task"`).

A paraphrase lands somewhere in embedding space the network never saw, and a policy conditioned on it may act
on neither task. Mapped to the task it most likely names, the policy is conditioned on that task's own training
sentence: it then acts exactly as for that sentence, and the instruction's words only choose the task. The
classifier is scikit-learn's L2-regularised logistic regression (its default strength), fit once on the stored
embeddings of the known instructions labelled by their task; with one task every instruction maps to it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torch import Tensor


class TaskMap:
    """Args: known_embeddings (N, D) of the known instructions; task_of_known (N,) the row, among them, of each
    one's task sentence."""

    def __init__(self, known_embeddings: Tensor, task_of_known: Sequence[int]):
        if len(task_of_known) != len(known_embeddings):
            raise ValueError(f"{len(task_of_known)} task labels for {len(known_embeddings)} known instructions.")
        self.tasks = sorted(set(task_of_known))
        self.classifier = None
        if len(self.tasks) > 1:
            from sklearn.linear_model import LogisticRegression

            x = known_embeddings.detach().cpu().double().numpy()
            # the default regularisation (C = 1; alpha = 1 where scikit-learn renamed it)
            self.classifier = LogisticRegression(max_iter=5000).fit(x, np.asarray(task_of_known))

    def __call__(self, embeddings: Tensor) -> Tensor:
        """(B, D) -> (B,) long: the row of each instruction's most likely task sentence."""
        if self.classifier is None:
            return torch.full((len(embeddings),), self.tasks[0], dtype=torch.long)
        rows = self.classifier.predict(embeddings.detach().cpu().double().numpy())
        return torch.as_tensor(rows, dtype=torch.long)
