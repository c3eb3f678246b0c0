"""Output directories of the tools: checked before anything runs."""

from __future__ import annotations

import os
from pathlib import Path


class OutputError(ValueError):
    """An output directory that cannot be used (one-line message)."""


def prepare_output_dir(path, create_parents: bool = False) -> Path:
    """Create ``path`` if needed and prove it writable.

    Parameters
    ----------
    path : path-like
    create_parents : bool
        False (for a directory the user named): its parent must already exist, so that a typo
        does not silently create a tree elsewhere. True for the tools' own defaults (``runs/...``).

    Raises
    ------
    OutputError
        Missing parent, not a directory, or not writable.
    """
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise OutputError(f"output directory {p}: exists and is not a directory")
    if not p.exists():
        if not create_parents and not p.parent.is_dir():
            raise OutputError(f"output directory {p}: parent {p.parent} does not exist")
        try:
            p.mkdir(parents=create_parents, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"output directory {p}: cannot create it ({exc.strerror})") from None
    if not os.access(p, os.W_OK | os.X_OK):
        raise OutputError(f"output directory {p}: not writable")
    probe = p / ".smrac_write_test"
    try:
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise OutputError(f"output directory {p}: not writable ({exc.strerror})") from None
    return p
