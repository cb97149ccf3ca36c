"""Computing on the valid points of one cloud only: the per-step case of an env, where a fixed-size,
masked cloud often holds a quarter fewer valid points than its size (rays that hit nothing)."""

from __future__ import annotations

import numpy as np
import torch


def valid_subset(mask: torch.Tensor, min_size: int = 0) -> torch.Tensor | None:
    """Ascending indices (K,) of the entries of ONE cloud's mask (1, M) worth computing on, or ``None``.

    The valid entries, topped up with the first invalid ones to at least ``min_size`` entries and at least
    one (they stay masked; an approximate k-NN window needs a minimum cloud size to run the same search). ``None`` when
    the subset would be the whole cloud, so the caller runs as before.
    """
    m = mask.shape[-1]
    valid = mask.reshape(m).cpu().numpy()  # numpy: a fraction of torch's per-op cost on one scan's mask
    idx = np.flatnonzero(valid)
    n_valid, min_size = idx.size, max(int(min_size), 1)  # a cloud without a valid point still runs on one entry
    if n_valid == m or max(n_valid, min_size) >= m:
        return None
    if n_valid < min_size:
        idx = np.sort(np.concatenate([idx, np.flatnonzero(~valid)[: min_size - n_valid]]))
    return torch.from_numpy(idx).to(mask.device)

