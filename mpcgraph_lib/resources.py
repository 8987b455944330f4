"""Where the bundled data files (maps, vessels) and the computed caches live.

In a wheel the repository's ``data/`` folder is shipped as ``mpcgraph_lib/data``;
in an editable install (the development set-up) it is the ``data/`` folder next to
the package.  :func:`data_dir` finds either.  :func:`cache_dir` is the folder of results that
are expensive to compute and depend only on their inputs (compiled NMPC code, terminal
ingredients), shared by every process of a Monte Carlo study.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["data_dir", "cache_dir"]


def cache_dir() -> Path:
    """Folder of cached computed results (``MPCGRAPH_CACHE``, default ``~/.cache/mpcgraph``).

    Returns
    -------
    pathlib.Path
        The folder (it may not exist yet).
    """
    return Path(os.environ.get("MPCGRAPH_CACHE", Path.home() / ".cache" / "mpcgraph"))


def data_dir(kind: str) -> Path:
    """Return the folder of bundled data of one kind.

    Parameters
    ----------
    kind : str
        Sub-folder name, ``"maps"`` or ``"vessels"``.

    Returns
    -------
    pathlib.Path
        The existing folder.
    """
    here = Path(__file__).resolve().parent
    for base in (here / "data", here.parent / "data"):
        if (base / kind).is_dir():
            return base / kind
    raise FileNotFoundError(f"bundled data folder {kind!r} not found next to {here}")
