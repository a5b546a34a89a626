"""All-or-nothing writing: datasets of the converters, JSON result files, BENCHMARKS.md.

A LeRobotDataset written in place and interrupted (Ctrl-C, SIGTERM, an error) leaves a root that
looks complete (`finalize()` rewrote `meta/info.json` with fewer episodes) or is corrupt (a parquet
file without its footer). `atomic_dataset_root` writes into the sibling `<root>.partial` instead and
renames it to `<root>` only when the writer finished, so `<root>` either holds a finished dataset or
does not exist. A stale `<root>.partial` of an earlier, killed run is deleted first; one converter
per root at a time.
"""

import contextlib
import json
import logging
import os
import shutil
import signal
from collections.abc import Iterator
from pathlib import Path

logger = logging.getLogger(__name__)


def write_text_atomic(path: Path, text: str) -> None:
    """Write `text` to `path` through a temporary sibling and a rename: never a half-written file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    tmp.write_text(text)
    os.replace(tmp, path)


def write_json_atomic(path: Path, obj: dict) -> None:
    """Write `obj` as indented JSON to `path`, atomically (`write_text_atomic`)."""
    write_text_atomic(path, json.dumps(obj, indent=2) + "\n")


def finish_partial(path: Path, partial: Path, obj: dict) -> Path:
    """A resumable result done: `obj` written as `path` (atomically), then its `partial` file removed; `path`."""
    write_json_atomic(path, obj)
    partial.unlink(missing_ok=True)
    return path


def partial_root(root: Path) -> Path:
    """The temporary sibling a conversion into `root` writes to."""
    return root.with_name(root.name + ".partial")


@contextlib.contextmanager
def atomic_dataset_root(root: Path, *, replace: bool = False) -> Iterator[Path]:
    """Yield `<root>.partial` (absent) to create the dataset in; rename it to `root` on success.

    On any exception (KeyboardInterrupt and SystemExit included) the partial folder is deleted and
    `root` is untouched. With `replace`, an existing `root` is deleted only once the new one is complete.
    """
    tmp = partial_root(root)
    if tmp.exists():
        logger.warning("Deleting %s, left by an interrupted earlier run", tmp)
        shutil.rmtree(tmp)
    root.parent.mkdir(parents=True, exist_ok=True)
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if replace and root.exists():
        shutil.rmtree(root)
    tmp.rename(root)


@contextlib.contextmanager
def sigterm_raises() -> Iterator[None]:
    """Turn SIGTERM into SystemExit(143) while the block runs, so cleanup code runs as for Ctrl-C."""

    def _raise(signum, frame):
        raise SystemExit(128 + signum)

    previous = signal.signal(signal.SIGTERM, _raise)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
