"""Error types of flexmanip.

User mistakes in arguments raise the built-in :class:`TypeError` (wrong kind
of value) or :class:`ValueError` (wrong value); see :mod:`flexmanip._validate`.
Files get their own type, so that a caller can tell "this file is bad" from
"my arguments are bad" with one ``except``:

* :class:`FileFormatError`, a :class:`ValueError`: a file that is malformed,
  truncated, foreign or inconsistent.  The message names the file and says
  what is wrong; ``path`` and ``reason`` hold them.
* :class:`ResultFileError` (from :meth:`SimulationResult.load`) and
  :class:`ParamsFileError` (from :meth:`ManipulatorParams.from_toml`) are its
  two kinds.

A missing file is not a format error: it raises :class:`FileNotFoundError`.
"""

from __future__ import annotations

import os

__all__ = ["FileFormatError", "ResultFileError", "ParamsFileError"]


class FileFormatError(ValueError):
    """A file that flexmanip cannot read: malformed, truncated, foreign or inconsistent.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    reason : str
        What is wrong with it.
    """

    def __init__(self, path: "str | os.PathLike[str]", reason: str) -> None:
        self.path = os.fspath(path) if isinstance(path, (str, os.PathLike)) else repr(path)
        self.reason = reason
        super().__init__(f"{self.path}: {reason}")

    def __reduce__(self):                     # picklable (Dask ships exceptions between processes)
        return (type(self), (self.path, self.reason))


class ResultFileError(FileFormatError):
    """A file given to :meth:`flexmanip.SimulationResult.load` that is not a valid saved result.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    reason : str
        What is wrong with it.
    """


class ParamsFileError(FileFormatError):
    """A TOML file given to :meth:`flexmanip.ManipulatorParams.from_toml` that is not valid parameters.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    reason : str
        What is wrong with it.
    """
