"""Probe (issue 45): would another classifier name the two-goal paraphrases' goals better than the task map's?

Scored on validation.json and on test.json (whose failures had been read, so it now serves for choosing too),
never on test_v2.json. Variants: scikit-learn's logistic regression at C = 0.1 ... 1000 (the task map uses its
default, C = 1), the same on embeddings centred on the known instructions' mean, the nearest task centroid, the
nearest known phrasing, and a span matcher (each word n-gram of the instruction against the n-grams that occur in
only one goal's training phrasings).

    python experiments/task_map_variants.py
"""

import json
import re
from pathlib import Path

import numpy as np
from sklearn.linear_model import LogisticRegression

from lerobot_tcfmp.envs.pusht_goal.goals import INSTRUCTIONS
from lerobot_tcfmp.nn.text import sentence_transformer_encode_fn
from lerobot_tcfmp.tcfmp.configuration_tcfmp import DEFAULT_TEXT_ENCODER

ROOT = Path(__file__).resolve().parents[1]


def ngrams(s: str, nmax: int = 5) -> set[str]:
    w = re.findall(r"[A-Za-z][A-Za-z'-]*", s)
    return {" ".join(w[i : i + n]) for n in range(1, nmax + 1) for i in range(len(w) - n + 1)}


def main() -> None:
    table = json.loads((ROOT / "configs/instructions/two_goal.json").read_text())["paraphrases"]
    goal_of = {s: g for g, s in INSTRUCTIONS.items()}
    known = [s for k, v in table.items() for s in (k, *v)]
    label = np.array([goal_of[k] for k, v in table.items() for _ in (k, *v)])
    sets = {}
    for name in ("validation", "test"):
        two_goal = json.loads((ROOT / f"benchmarks/instructions/{name}.json").read_text())["two_goal"]
        sets[name] = [(p, g) for g, ps in two_goal.items() for p in ps]
    counts: dict[str, dict[str, int]] = {g: {} for g in set(label)}
    for s, g in zip(known, label, strict=True):
        for x in ngrams(s):
            counts[g][x] = counts[g].get(x, 0) + 1
    spans = {g: [x for x, c in cg.items() if c >= 2 and all(x not in counts[h] for h in counts if h != g)]
             for g, cg in counts.items()}  # fmt: skip
    texts = sorted(set(known) | {p for s in sets.values() for p, _ in s} | {x for v in spans.values() for x in v}
                   | {x for s in sets.values() for p, _ in s for x in ngrams(p)})  # fmt: skip
    emb = dict(zip(texts, np.asarray(sentence_transformer_encode_fn(DEFAULT_TEXT_ENCODER)(texts)), strict=True))

    def e(ts):
        return np.stack([emb[t] for t in ts])

    K = e(known)
    mu = K.mean(0)
    centroid = {g: K[label == g].mean(0) for g in set(label)}
    methods = {}
    for C in (0.1, 1, 10, 100, 1000):
        m = LogisticRegression(C=C, max_iter=5000).fit(K, label)
        methods[f"logistic C={C}"] = lambda P, m=m: m.predict(e(P))
        m = LogisticRegression(C=C, max_iter=5000).fit(K - mu, label)
        methods[f"logistic, centred, C={C}"] = lambda P, m=m: m.predict(e(P) - mu)
    methods["nearest centroid"] = lambda P: np.array([max(centroid, key=lambda g: x @ centroid[g]) for x in e(P)])
    methods["nearest known phrasing"] = lambda P: label[(e(P) @ K.T).argmax(1)]
    methods["span matcher"] = lambda P: np.array(
        [max(spans, key=lambda g: (e(list(ngrams(p))) @ e(spans[g]).T).max()) for p in P]
    )
    for name, pairs in sets.items():
        prompts, goals = [p for p, _ in pairs], np.array([g for _, g in pairs])
        for method, predict in methods.items():
            print(f"{name:10s} {method:28s} {100 * (predict(prompts) == goals).mean():5.1f} % name the goal")


if __name__ == "__main__":
    main()
