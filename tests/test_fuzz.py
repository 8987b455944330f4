"""Bounded fuzzing of the map and vessel loaders: the only exceptions allowed are MapError / VesselError.

Inputs: arbitrary JSON-like values, mutations of the valid built-in documents (keys deleted,
values replaced by arbitrary values or by values of another type), and arbitrary bytes or
text (plus byte-level mutations of the built-in files) written to a file and loaded by path.
Bounded by the hypothesis profile of ``conftest.py`` (60 derandomized examples per test).
"""

from __future__ import annotations

import copy
import json
import tomllib

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mpcgraph_lib import maps, vessels
from mpcgraph_lib.errors import MapError, MpcGraphError, VesselError
from mpcgraph_lib.resources import data_dir

MAP_TEXT = {n: (data_dir("maps") / f"{n}.geojson").read_text(encoding="utf-8") for n in maps.builtin_maps()}
VESSEL_TEXT = {n: (data_dir("vessels") / f"{n}.toml").read_text(encoding="utf-8") for n in vessels.builtin_vessels()}
MAP_DOCS = {n: json.loads(t) for n, t in MAP_TEXT.items()}
VESSEL_DOCS = {n: tomllib.loads(t) for n, t in VESSEL_TEXT.items()}

numbers = st.one_of(
    st.integers(),
    st.integers(-(10**400), 10**400),
    st.floats(),
    st.sampled_from([0, -1, 1e308, -1e308, 1e-320, float("nan"), float("inf")]),
)
scalars = st.one_of(
    st.none(),
    st.booleans(),
    numbers,
    st.text(max_size=12),
    st.sampled_from(
        ["Feature", "FeatureCollection", "Polygon", "MultiPolygon", "workspace", "obstacle", "kg", "m", "1; 1; m"]
    ),
)
json_values = st.recursive(
    scalars,
    lambda kids: st.one_of(st.lists(kids, max_size=5), st.dictionaries(st.text(max_size=8), kids, max_size=5)),
    max_leaves=25,
)

# fuzzing draws big, rejected-in-the-first-check inputs: no per-example health checks
fuzz = settings(suppress_health_check=list(HealthCheck))


def _paths(doc, prefix=()):
    """Every path (tuple of keys / indices) into a nested document, the root included."""
    yield prefix
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc[:6]):  # the first few elements of long coordinate lists
            yield from _paths(v, prefix + (i,))


def _other_type(value):
    """A value of another JSON type carrying similar content."""
    if isinstance(value, dict):
        return list(value.values())
    if isinstance(value, list):
        return {str(i): v for i, v in enumerate(value)}
    if isinstance(value, str):
        return [value]
    if isinstance(value, bool):
        return int(value)
    if isinstance(value, (int, float)):
        return str(value)
    return {}


@st.composite
def mutated(draw, docs):
    """A deep copy of one of ``docs`` with 1-4 random deletions, replacements or type changes."""
    doc = copy.deepcopy(docs[draw(st.sampled_from(sorted(docs)))])
    for _ in range(draw(st.integers(1, 4))):
        paths = [p for p in _paths(doc) if p]
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent = doc
        for k in path[:-1]:
            parent = parent[k]
        key = path[-1]
        op = draw(st.sampled_from(["delete", "replace", "retype", "duplicate"]))
        if op == "delete":
            del parent[key]
        elif op == "replace":
            parent[key] = draw(json_values)
        elif op == "retype":
            parent[key] = _other_type(parent[key])
        elif isinstance(parent, list):
            parent.append(copy.deepcopy(parent[key]))
        else:
            parent[key + "_"] = copy.deepcopy(parent[key])
    return doc


def _only(exc_type, fn, *args):
    """Call ``fn``; any exception must be ``exc_type`` (a MpcGraphError) with a one-line message."""
    try:
        fn(*args)
    except exc_type as exc:
        assert isinstance(exc, MpcGraphError)
        assert str(exc) and "\n" not in str(exc)


@fuzz
@given(json_values)
def test_map_from_arbitrary_json(doc):
    _only(MapError, maps.map_from_geojson, doc)


@fuzz
@given(json_values)
def test_vessel_from_arbitrary_json(doc):
    _only(VesselError, vessels.vessel_from_dict, doc)


@fuzz
@given(mutated(MAP_DOCS))
def test_map_from_mutated_builtin(doc):
    _only(MapError, maps.map_from_geojson, doc)


@fuzz
@given(mutated(VESSEL_DOCS))
def test_vessel_from_mutated_builtin(doc):
    _only(VesselError, vessels.vessel_from_dict, doc)


@st.composite
def mutated_text(draw, texts):
    """One of ``texts`` as bytes with a few random byte edits (insert, delete, overwrite, truncate)."""
    b = bytearray(texts[draw(st.sampled_from(sorted(texts)))].encode("utf-8"))
    for _ in range(draw(st.integers(1, 4))):
        i = draw(st.integers(0, len(b)))
        op = draw(st.sampled_from(["insert", "delete", "overwrite", "truncate"]))
        if op == "insert":
            b[i:i] = draw(st.binary(min_size=1, max_size=8) | st.text(max_size=8).map(str.encode))
        elif op == "delete":
            del b[i : i + draw(st.integers(1, 40))]
        elif op == "overwrite":
            b[i : i + 1] = draw(st.binary(min_size=1, max_size=1))
        else:
            del b[i:]
    return bytes(b)


file_contents = st.one_of(
    st.binary(max_size=200), st.text(max_size=200).map(str.encode), json_values.map(lambda v: json.dumps(v).encode())
)


@pytest.fixture(scope="module")
def scratch(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


@fuzz
@given(st.one_of(file_contents, mutated_text(MAP_TEXT)))
def test_load_map_from_arbitrary_bytes(scratch, content):
    path = scratch / "fuzz.geojson"
    path.write_bytes(content)
    _only(MapError, maps.load_map, path)


@fuzz
@given(st.one_of(file_contents, mutated_text(VESSEL_TEXT)))
def test_load_vessel_from_arbitrary_bytes(scratch, content):
    path = scratch / "fuzz.toml"
    path.write_bytes(content)
    _only(VesselError, vessels.load_vessel, path)


@pytest.mark.parametrize(
    "text",
    [
        "x = " + "9" * 5000,
        "x = " + "[" * 100_000,
        "x = 1e99999",
        "[rigid_body]\nm = { value = " + "9" * 400 + ', unit = "kg" }',
    ],
)
def test_load_vessel_extreme_toml(tmp_path, text):
    """Integers beyond the digit limit, nesting beyond the recursion limit, overflowing floats."""
    path = tmp_path / "extreme.toml"
    path.write_text(text, encoding="utf-8")
    _only(VesselError, vessels.load_vessel, path)


@pytest.mark.parametrize(
    "text",
    [
        '{"type": "FeatureCollection", "features": [], "n": ' + "9" * 5000 + "}",
        '{"type": "FeatureCollection", "features": [{"type": "Feature", "properties": '
        '{"role": "workspace"}, "geometry": {"type": "Polygon", "coordinates": '
        "[[[0, 0], [" + "9" * 400 + ", 0], [1, 1], [0, 0]]]}}]}",
        '{"type": "FeatureCollection", "features": [{"type": "Feature", "properties": '
        '{"role": "workspace"}, "geometry": {"type": "Polygon", "coordinates": '
        "[[0, 0, 5, 5]]}}]}",
    ],
)
def test_load_map_extreme_json(tmp_path, text):
    """A 5000-digit integer, a 400-digit coordinate, a ring that is a single position."""
    path = tmp_path / "extreme.geojson"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(MapError):
        maps.load_map(path)


def test_vessel_whose_inertia_overflows():
    doc = copy.deepcopy(VESSEL_DOCS["fully-actuated"])
    doc["rigid_body"]["m"]["value"] = 1e308
    doc["added_mass"]["X_udot"]["value"] = -1e308
    with pytest.raises(VesselError, match="overflows"):
        vessels.vessel_from_dict(doc)
