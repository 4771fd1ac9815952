"""Checkpoint directory of a sweep: one file per finished chunk, written atomically.

Layout of ``PATH/``: ``sweep.json`` (the run's fingerprint: model and its parameters, fixed
arguments, distributions, n, seed, sampling, chunk size, delaystab version) and
``chunk-NNNNNN.npz`` (the chunk's parameter values and results).  A chunk file appears only when
its chunk is complete (``delaystab._io.atomic_write_bytes``), so an interrupted or failed run,
a killed worker or a killed parent lose at most the chunks in flight.  A directory holding another
run's fingerprint is refused, never overwritten.
"""
from __future__ import annotations

import io
import json
import os
from pathlib import Path

import numpy as np

from .._io import atomic_write_bytes
from .._json import dumps, jsonable, write_json

__all__ = ["Checkpoint"]

_FIELDS = ("abscissa", "root", "n_unstable", "on_axis", "certified", "method")
_META = "sweep.json"


class Checkpoint:
    """A sweep's checkpoint directory.

    Parameters
    ----------
    path : str or os.PathLike
        Directory (created if missing; an existing one must be empty or hold this run).
    fingerprint : dict
        What identifies the run; compared with the saved one.

    Raises
    ------
    ValueError
        ``path`` is a file, a non-empty directory that is not a sweep checkpoint, or the
        checkpoint of a different run (the message names the first differing field).
    """

    def __init__(self, path, fingerprint: dict):
        self.path = Path(os.fspath(path))
        self.fingerprint = jsonable(fingerprint)
        meta = self.path / _META
        if self.path.exists() and not self.path.is_dir():
            raise ValueError(f"checkpoint {str(self.path)!r} is a file; give a directory path")
        if meta.exists():
            saved = json.loads(meta.read_text(encoding="utf-8"))
            for key in sorted(set(saved) | set(self.fingerprint)):
                if dumps(saved.get(key)) != dumps(self.fingerprint.get(key)):
                    raise ValueError(
                        f"checkpoint {str(self.path)!r} belongs to a different sweep ({key!r} "
                        f"differs: saved {saved.get(key)!r}, now {self.fingerprint.get(key)!r}); "
                        "give another path or remove it")
        else:
            if self.path.is_dir() and any(self.path.iterdir()):
                raise ValueError(f"checkpoint {str(self.path)!r} is a non-empty directory without "
                                 f"{_META}; refusing to write into it")
            try:
                self.path.mkdir(parents=True, exist_ok=True)
                write_json(meta, self.fingerprint)
            except OSError as exc:
                raise ValueError(f"checkpoint {str(self.path)!r}: cannot create it "
                                 f"({exc.strerror or exc})") from None

    def _file(self, c: int) -> Path:
        return self.path / f"chunk-{c:06d}.npz"

    def load(self, c: int, values: np.ndarray):
        """The saved results of chunk c, or None (missing, unreadable, or other values)."""
        f = self._file(c)
        if not f.exists():
            return None
        try:
            with np.load(f, allow_pickle=False) as z:
                if not np.array_equal(z["values"], values):
                    return None
                out = {k: z[k].copy() for k in _FIELDS}
                out["errors"] = [tuple(e) for e in json.loads(str(z["errors"]))]
        except (OSError, ValueError, KeyError):
            return None
        return out

    def save(self, c: int, values: np.ndarray, out: dict) -> None:
        """Write chunk c atomically."""
        buf = io.BytesIO()
        np.savez(buf, values=values, errors=np.array(json.dumps(jsonable(out["errors"]))),
                 **{k: out[k] for k in _FIELDS})
        atomic_write_bytes(self._file(c), buf.getvalue())
