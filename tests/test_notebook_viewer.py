"""``recording.show``: Rerun's notebook viewer for a ``.rrd`` file, made headless (no browser,
no viewer process), with the file's bytes queued for the widget."""

from __future__ import annotations

import pytest

from mpcgraph_lib import recording
from mpcgraph_lib.errors import ConfigError

rerun_notebook = pytest.importorskip("rerun_notebook")


@pytest.fixture
def rrd(tmp_path):
    import rerun as rr

    path = tmp_path / "tiny.rrd"
    rec = rr.RecordingStream(application_id="mpcgraph", recording_id="tiny")
    rec.save(str(path), default_blueprint=recording.blueprint())
    rec.log("world/obstacles", rr.LineStrips2D([[[0, 0], [1, 0], [1, 1], [0, 0]]]), static=True)
    rec.flush()
    rec.disconnect()
    return path


def test_show_sends_the_file_to_the_widget(rrd, monkeypatch):
    sent = []
    monkeypatch.setattr(rerun_notebook.Viewer, "send_rrd", lambda self, data: sent.append(data))
    viewer = recording.show(rrd, width=800, height=500)
    assert isinstance(viewer, rerun_notebook.Viewer)
    assert sent == [rrd.read_bytes()]
    # the widget's model, which a saved notebook keeps, holds the sizes and no recording data
    state = viewer.get_state()
    assert (state["_width"], state["_height"]) == (800, 500)
    assert state["_url"] is None and len(str(state["_esm"])) < 1000


def test_show_defaults_to_the_cell_width(rrd):
    state = recording.show(rrd).get_state()
    assert (state["_width"], state["_height"]) == ("auto", 600)


def test_show_names_a_missing_file(tmp_path):
    with pytest.raises(ConfigError, match=r"^path '.*nothing\.rrd': no such recording file$"):
        recording.show(tmp_path / "nothing.rrd")
    with pytest.raises(ConfigError, match="no such recording file"):
        recording.show(tmp_path)  # a folder


@pytest.mark.parametrize(("name", "value"), [("width", 0), ("width", "wide"), ("height", 10**6), ("height", True)])
def test_show_rejects_a_bad_size(rrd, name, value):
    with pytest.raises(ConfigError, match=rf"^{name} {value!r} is not 'auto'") as err:
        recording.show(rrd, **{name: value})
    assert err.value.arguments == (name,)
