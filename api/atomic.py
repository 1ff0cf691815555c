"""Atomic file writes: each file is written under a temporary name beside its final one
and renamed into place only when every file of the set is written, so a reader never
sees half a file and a failure (disk full, permissions) leaves earlier files untouched."""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path


def write_files_atomically(files: Mapping[Path, bytes]) -> list[Path]:
    """Write every `path -> data` of `files` (their directories must exist); return the
    paths. Nothing else is deleted."""
    staged: list[tuple[Path, Path]] = []
    try:
        for final, data in files.items():
            tmp = final.with_name(f".{final.name}.tmp-{os.getpid()}")
            staged.append((tmp, final))
            tmp.write_bytes(data)
        for tmp, final in staged:
            os.replace(tmp, final)
    finally:
        for tmp, _ in staged:
            try:
                tmp.unlink(missing_ok=True)
            except OSError:  # not ours to remove (e.g. a directory of that name)
                pass
    return [final for _, final in staged]


def write_file_atomically(path: Path, data: bytes) -> None:
    write_files_atomically({path: data})
