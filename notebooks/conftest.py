"""The notebooks under nbval (``make test``, short mode): each must also write its files.

nbval runs every code cell of every notebook and fails on an error; after a notebook's last
cell has passed, its files of :data:`mpcgraph_lib.reproduce.OUTPUTS` are checked in the
folder the kernel wrote to (``notebook_settings().figures``: ``figures/fast/`` unless
``MPCGRAPH_FIGURES`` is set) by :func:`mpcgraph_lib.reproduce.missing_outputs`, the check
``mpcgraph reproduce`` makes; a file missing, left from an earlier run or empty fails that
last cell's test.  So one run of the notebooks tests both that they execute and that they
write every figure.
"""

from __future__ import annotations

import time

import pytest

from mpcgraph_lib import reproduce

_started: dict[str, float] = {}  # notebook path -> time.time() when its first cell was set up
_last: dict[str, object] = {}  # notebook path -> its last collected cell


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_setup(item: pytest.Item) -> None:
    _started.setdefault(str(item.path), time.time())


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo):
    outcome = yield
    report = outcome.get_result()
    key = str(item.path)
    if key not in _last:
        _last[key] = [i for i in item.session.items if str(i.path) == key][-1]
    if call.when != "call" or not report.passed or item is not _last[key]:
        return
    missing = reproduce.missing_outputs(item.path.stem, reproduce.notebook_settings().figures, _started[key])
    if missing:
        report.outcome = "failed"
        report.longrepr = str(reproduce.NotebookOutputsMissing(item.path.name, missing))
