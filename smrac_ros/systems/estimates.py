"""Learned estimates on disk: what one flight learned, to start the next one from.

The file is YAML (n rows, one per degree of freedom; p regressor columns, the system's regressor's)::

    A_hat: [[...p numbers...], ...]                # n x p, per regressor entry
    B_hat: [[...], ...]                            # n x (inputs)
    scenario: paper_disturbed                      # where it was learned (information only)
    t_s: 20.0
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml


class EstimatesFileError(ValueError):
    """An estimates file that cannot be used; the message names the file and the field."""


def save_estimates(path, A_hat, B_hat, **info) -> Path:
    """Write ``A_hat`` (n x p) and ``B_hat`` (n x inputs) to ``path``; returns the path written."""
    path = Path(path)
    doc = {"A_hat": np.asarray(A_hat, dtype=float).tolist(), "B_hat": np.asarray(B_hat, dtype=float).tolist(), **info}
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(yaml.safe_dump(doc, sort_keys=False))
    tmp.replace(path)                    # never a half-written file
    return path


def load_estimates(path, columns: int = 10, rows: int = 3, inputs: int = 3):
    """``(A_hat, B_hat)`` from a file written by :func:`save_estimates`.

    ``columns``: the regressor's length the controller uses (its system's, with any extra terms);
    ``rows``: the degrees of freedom; ``inputs``: the input's length.

    Raises
    ------
    EstimatesFileError
        Unreadable, not YAML, a field missing, of the wrong shape, non-finite, or B_hat singular.
    """
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise EstimatesFileError(f"{path}: cannot read the estimates file ({exc.strerror})") from None
    except yaml.YAMLError as exc:
        raise EstimatesFileError(f"{path}: not valid YAML ({exc.__class__.__name__})") from None
    if not isinstance(doc, dict):
        raise EstimatesFileError(f"{path}: expected a mapping with A_hat and B_hat")
    out = []
    for key, shape in (("A_hat", (rows, columns)), ("B_hat", (rows, inputs))):
        if key not in doc:
            raise EstimatesFileError(f"{path}: {key} is missing")
        try:
            M = np.array(doc[key], dtype=float)
        except (TypeError, ValueError):
            raise EstimatesFileError(f"{path}: {key} must be a {shape[0]} x {shape[1]} list of numbers") from None
        if M.shape != shape or not np.all(np.isfinite(M)):
            raise EstimatesFileError(f"{path}: {key} must be {shape[0]} x {shape[1]} finite numbers, got shape {M.shape}")
        out.append(M)
    if np.linalg.matrix_rank(out[1]) < min(rows, inputs):
        raise EstimatesFileError(f"{path}: B_hat is singular")
    return out[0], out[1]
