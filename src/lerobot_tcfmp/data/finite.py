"""The converters' refusal of non-finite source data: a NaN poisons the normalisation stats."""

import numpy as np


def check_finite_frames(arrays: dict[str, np.ndarray], episode: int, source: str) -> None:
    """Raise ValueError naming the episode, frame and key of the first NaN/inf in `arrays` ((T, ...) each)."""
    for key, values in arrays.items():
        bad = ~np.isfinite(np.asarray(values, dtype=np.float64)).reshape(len(values), -1).all(axis=1)
        if bad.any():
            frame = int(np.flatnonzero(bad)[0])
            raise ValueError(
                f"{source}: episode {episode}, frame {frame}: `{key}` is not finite ({values[frame]}); "
                f"{int(bad.sum())} frame(s) of that episode are. A NaN in the data poisons the normalisation "
                "stats and every training step: fix or drop the episode in the source, then convert again. "
                "Nothing was written."
            )
