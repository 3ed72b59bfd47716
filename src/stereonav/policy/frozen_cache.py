"""A per-sample memo of a frozen sub-network's output, for the training stages that freeze it.

In a depth baseline's ``policy`` stage the depth network is frozen (eval mode, no gradients), so
its depth image of a training frame is the same every epoch. Computing it is most of the stage's
cost at 336×188 (docs/training.md, "The frozen depth cache"); the memo computes it once per frame.

A sample is keyed by the bytes of its input images (a 128-bit BLAKE2b digest of each image in
turn), not by its dataset index, so a lookup can never return another frame's output: a resized,
re-ordered or augmented batch simply misses. The memo is only valid while the sub-network's weights
stay fixed, so the owner clears it whenever they may change (a new stage, a loaded state).
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Sequence

import torch


def sample_keys(batch: dict, keys: Sequence[str]) -> list[bytes]:
    """One digest per sample of the tensors ``batch[k]`` for ``k`` in ``keys`` (all (B, ...))."""
    arrays = [torch.as_tensor(batch[k]).detach().cpu().contiguous() for k in keys]
    n = arrays[0].shape[0]
    if any(a.shape[0] != n for a in arrays):
        raise ValueError(f"batch entries {list(keys)} differ in batch size: {[a.shape[0] for a in arrays]}")
    out = []
    for i in range(n):
        h = hashlib.blake2b(digest_size=16)
        for a in arrays:
            h.update(str((a.dtype, tuple(a.shape[1:]))).encode())
            h.update(a[i].numpy().tobytes())
        out.append(h.digest())
    return out


class FrozenOutputCache:
    """``cache(batch, fn)``: ``fn(batch)`` (B, ...) with the rows of samples seen before taken from memory.

    ``fn`` runs once, on the sub-batch of the samples not stored yet. New rows are kept (on the CPU)
    while the stored bytes stay within ``max_bytes``; past that, the rest is recomputed each time.
    """

    def __init__(self, keys: Sequence[str], max_bytes: int):
        if max_bytes <= 0:
            raise ValueError(f"a frozen-output cache needs a positive byte budget, got {max_bytes}")
        self.keys = tuple(keys)
        self.max_bytes = int(max_bytes)
        self._rows: dict[bytes, torch.Tensor] = {}
        self.nbytes = 0
        self.hits = 0
        self.misses = 0

    def __len__(self) -> int:
        return len(self._rows)

    def __call__(self, batch: dict, fn: Callable[[dict], torch.Tensor], device: torch.device | str = "cpu") -> torch.Tensor:
        """(B, ...) on ``device``: ``fn(batch)`` row by row, stored rows taken from memory."""
        digests = sample_keys(batch, self.keys)
        rows: list[torch.Tensor | None] = [self._rows.get(d) for d in digests]
        missing = [i for i, r in enumerate(rows) if r is None]
        self.hits += len(rows) - len(missing)
        self.misses += len(missing)
        if missing:
            fresh = fn({k: _take(v, missing, len(rows)) for k, v in batch.items()})  # (len(missing), ...)
            for j, i in enumerate(missing):
                row = fresh[j].detach().to("cpu", copy=True)
                rows[i] = row
                size = row.numel() * row.element_size()
                if self.nbytes + size <= self.max_bytes:
                    self._rows[digests[i]] = row
                    self.nbytes += size
        return torch.stack([r for r in rows if r is not None]).to(device)


def _take(value, index: list[int], batch_size: int):
    """The rows ``index`` of a per-sample entry; other entries (scalars, odd shapes) pass through."""
    shape = getattr(value, "shape", None)
    if shape is not None and len(shape) > 0 and shape[0] == batch_size:
        return value[index]
    return value
