"""Writing a file whole or not at all: the one helper every output of the project goes through.

A file is written to a temporary name beside its target (``.NAME.XXXX.tmp``, so a dataset's or a
run's cleanup recognises leftovers by the ``.tmp`` suffix), flushed and fsync'ed, renamed over the
target with ``os.replace`` (atomic on POSIX), and the directory is fsync'ed so that the rename
itself survives a power cut. If writing fails, the temporary file is removed and the target is
untouched: a kill or a crash never leaves half a checkpoint, half a JSON or half a figure.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

TMP_SUFFIX = ".tmp"


def fsync_dir(directory: Path) -> None:
    """Make a rename inside ``directory`` durable (a no-op where directories cannot be opened)."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def commit(tmp: str | os.PathLike, path: str | os.PathLike) -> None:
    """fsync ``tmp`` (already closed), rename it over ``path``, fsync the directory."""
    with open(tmp, "rb") as fh:
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    fsync_dir(Path(path).parent)


@contextmanager
def atomic_write(path: str | os.PathLike, mode: str = "w") -> Iterator[IO[Any]]:
    """``with atomic_write(path) as f: f.write(...)``: ``path`` holds all of it afterwards, or is as it was."""
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_write writes a whole file: mode 'w' or 'wb', got {mode!r}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=TMP_SUFFIX, dir=path.parent)
    try:
        with os.fdopen(fd, mode) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
        fsync_dir(path.parent)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_text(path: str | os.PathLike, text: str) -> Path:
    with atomic_write(path) as fh:
        fh.write(text)
    return Path(path)


def write_json(path: str | os.PathLike, payload: Any, indent: int | None = 1) -> Path:
    """JSON with a final newline."""
    with atomic_write(path) as fh:
        json.dump(payload, fh, indent=indent)
        fh.write("\n")
    return Path(path)


def write_lines(path: str | os.PathLike, lines) -> Path:
    """One string per line (a JSONL file's records, already serialised)."""
    with atomic_write(path) as fh:
        for line in lines:
            fh.write(line + "\n")
    return Path(path)


def save_figure(fig, path: str | os.PathLike, **savefig_kwargs) -> Path:
    """``fig.savefig`` into ``path`` atomically; the format follows the file's suffix."""
    path = Path(path)
    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, format=path.suffix.lstrip(".") or "png", **savefig_kwargs)
    return path


def torch_save(obj: Any, path: str | os.PathLike) -> Path:
    """``torch.save`` atomically (torch is imported here only when called)."""
    import torch

    with atomic_write(path, "wb") as fh:
        torch.save(obj, fh)
    return Path(path)
