"""Where the bundled data files (maps, vessels) live.

In a wheel the repository's ``data/`` folder is shipped as ``mpcgraph_lib/data``;
in an editable install (the development set-up) it is the ``data/`` folder next to
the package.  :func:`data_dir` finds either.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["data_dir"]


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
