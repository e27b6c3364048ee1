"""Results files: NAME.npz + NAME.json written atomically and read back exactly."""

from __future__ import annotations

import functools
import json
import warnings

import numpy as np
import pytest

from nhmf import _files, errors, paper
from nhmf.model import load
from nhmf.results import ARRAYS, Results, coordinate_units, files


@functools.cache
def run() -> Results:
    """A short adaptive-free paper run, with the summary the CLI adds."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", errors.ForceNotControllableWarning)
        r = paper.simulate(t_end=0.3)
    r.meta["summary"] = paper.summary(r)
    return r


def assert_same(a: Results, b: Results) -> None:
    """Every array equal bit for bit (NaN where NaN, same dtype and shape), meta equal as
    strict JSON writes it."""
    for attr in ARRAYS:
        x, y = getattr(a, attr), getattr(b, attr)
        assert x.dtype == y.dtype and x.shape == y.shape, attr
        assert np.array_equal(x, y, equal_nan=True), attr
        assert np.array_equal(np.signbit(x), np.signbit(y)), attr  # -0.0 kept
    assert b.meta == json.loads(_files.dumps(a.meta))


def test_files_of_a_stem_or_either_name(tmp_path):
    pair = (tmp_path / "paper.npz", tmp_path / "paper.json")
    for given in ("paper", "paper.npz", "paper.json"):
        assert files(tmp_path / given) == pair
    assert files(tmp_path / "run.v2") == (tmp_path / "run.v2.npz", tmp_path / "run.v2.json")


@pytest.mark.parametrize("name", ["paper", "paper.npz", "paper.json"])
def test_write_then_read_is_exact(tmp_path, name):
    r = run()
    written = r.write(tmp_path / name)
    assert [p.name for p in written] == ["paper.npz", "paper.json"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["paper.json", "paper.npz"]
    for path in ("paper", "paper.npz", "paper.json"):
        assert_same(r, Results.read(tmp_path / path))


def test_the_json_is_small_and_describes_the_arrays(tmp_path):
    r = run()
    npz, js = r.write(tmp_path / "paper")
    doc = json.loads(js.read_text())
    assert doc["format"] == "nhmf-results" and doc["version"] == 1 and doc["arrays"] == "paper.npz"
    assert doc["shapes"]["q"] == [r.t.size, 3] and doc["shapes"]["lambda"] == [r.t.size, 1]
    assert doc["meta"]["summary"]["errors"] and doc["meta"]["robot"] == "trolley"
    assert not set(ARRAYS.values()) & set(doc)  # no arrays unless asked
    assert js.stat().st_size < 4_000 < npz.stat().st_size
    with np.load(npz, allow_pickle=False) as data:  # plain NumPy reads it
        assert np.array_equal(data["lambda"], r.lambda_)


def test_json_arrays_on_request_and_json_alone_reads_back_exactly(tmp_path):
    r = run()
    r = Results(**{a: getattr(r, a).copy() for a in ARRAYS}, meta=dict(r.meta))
    r.q_d[0, 0] = np.nan  # no desired configuration at that sample: null in JSON
    r.tau[1, 0] = -0.0
    npz, js = r.write(tmp_path / "run", json_arrays=True)
    doc = json.loads(js.read_text(), parse_constant=lambda c: pytest.fail(f"bare {c}"))
    assert doc["q_d"][0][0] is None and np.shape(doc["q"]) == (r.t.size, 3)
    npz.unlink()  # the JSON alone holds everything
    assert_same(r, Results.read(js))


def test_write_json_keeps_the_full_array_schema(tmp_path):
    r = run()
    data = json.loads(r.write_json(tmp_path / "old.json").read_text())
    assert np.shape(data["lambda"]) == (r.t.size, 1) and data["meta"]["robot"] == "trolley"
    assert_same(r, Results.read(tmp_path / "old.json"))


def test_writes_are_atomic_a_full_disk_keeps_the_old_files(tmp_path, request):
    r = run()
    npz, js = r.write(tmp_path / "paper")
    before = npz.read_bytes(), js.read_bytes()
    request.getfixturevalue("full_disk")
    with pytest.raises(OSError, match="No space"):
        r.write(tmp_path / "paper")
    assert (npz.read_bytes(), js.read_bytes()) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["paper.json", "paper.npz"]


def test_read_names_what_is_wrong(tmp_path):
    r = run()
    with pytest.raises(
        errors.ResultsFileError, match=r"nothing\.npz'.*neither it nor nothing\.json"
    ):
        Results.read(tmp_path / "nothing")
    npz, js = r.write(tmp_path / "paper")
    npz.write_bytes(b"not a zip")
    with pytest.raises(errors.ResultsFileError, match="not a NumPy .npz archive"):
        Results.read(js)
    npz.unlink()
    with pytest.raises(errors.ResultsFileError, match="holds no arrays .*--json"):
        Results.read(js)
    js.write_text("[1, 2]")
    with pytest.raises(errors.ResultsFileError, match="expected a JSON object"):
        Results.read(js)
    js.write_text("{")
    with pytest.raises(errors.ResultsFileError, match="not readable as JSON"):
        Results.read(js)
    js.unlink()
    arrays = r.arrays()
    arrays["q"] = arrays["q"][:-1]
    np.savez(npz, **arrays)
    with pytest.raises(errors.ResultsFileError, match=r"'q' must be numbers with \d+ rows"):
        Results.read(npz)
    del arrays["q"]
    np.savez(npz, **arrays)
    with pytest.raises(errors.ResultsFileError, match="missing array"):
        Results.read(npz)
    assert issubclass(errors.ResultsFileError, (errors.NhmfError, ValueError))


def test_only_numbers_are_written(tmp_path):
    r = run()
    bad = Results(**{a: getattr(r, a) for a in ARRAYS}, meta={})
    bad.eta = bad.eta.astype(object)
    with pytest.raises(errors.SettingError, match="results arrays eta must hold numbers"):
        bad.write(tmp_path / "x")
    assert list(tmp_path.iterdir()) == []


def test_a_pickled_object_array_is_refused(tmp_path):
    arrays = {k: v for k, v in run().arrays().items()}
    arrays["meta"] = np.array([{"evil": 1}], dtype=object)
    np.savez(tmp_path / "x.npz", **arrays)
    with pytest.raises(errors.ResultsFileError, match="not a NumPy .npz archive"):
        Results.read(tmp_path / "x.npz")


def test_coordinate_units_from_the_joints(tmp_path):
    from conftest import joint_xml, link_xml, write_urdf

    assert coordinate_units(load("trolley")) == ["m", "m", "rad"]
    body = (
        link_xml("base", 5.0)
        + link_xml("slider", 1.0)
        + link_xml("arm", 1.0)
        + joint_xml(
            "lift",
            "base",
            "slider",
            kind="prismatic",
            axis="0 0 1",
            extra="<limit lower='0' upper='1' effort='10' velocity='1'/>",
        )
        + joint_xml(
            "elbow",
            "slider",
            "arm",
            kind="revolute",
            axis="0 0 1",
            extra="<limit lower='-1' upper='1' effort='10' velocity='1'/>",
        )
    )
    robot = load(write_urdf(tmp_path, body))
    assert robot.coordinate_names[3:] == ("lift", "elbow")
    assert coordinate_units(robot) == ["m", "m", "rad", "m", "rad"]


def test_status_and_failure_are_read_back(tmp_path):
    ok = run()
    assert ok.status == "ok" and not ok.failed and ok.failure is None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        bad = paper.simulate(dt=0.1, on_failure="keep")
    assert bad.failed
    bad.write(tmp_path / "bad.json")
    back = Results.read(tmp_path / "bad.json")
    assert back.status == "failed" and back.failed
    assert back.failure == bad.failure and back.failure["kind"] == "SimulationDivergedError"
    assert_same(bad, back)
    for meta, what in (({"status": "broken"}, "status must be one of ok, failed"),
                       ({"status": "failed"}, "failure must be an object")):  # fmt: skip
        doc = json.loads((tmp_path / "bad.json").read_text())
        doc["meta"] = meta
        (tmp_path / "bad.json").write_text(json.dumps(doc))
        with pytest.raises(errors.ResultsFileError, match=what):
            Results.read(tmp_path / "bad.json")
    old = Results(**{a: getattr(ok, a) for a in ARRAYS}, meta={})  # written before status
    assert old.status == "ok" and old.failure is None


def test_repr_is_one_short_line():
    text = repr(run())
    assert "\n" not in text and len(text) < 300 and "samples" in text and ", ok;" in text
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        bad = repr(paper.simulate(dt=0.1, on_failure="keep"))
    assert "failed at t = 0.8 s (SimulationDivergedError)" in bad and len(bad) < 300


def test_repr_is_one_short_line_of_shapes_not_the_arrays():
    r = run()
    text = repr(r)
    n = r.t.size
    assert "\n" not in text and len(text) < 300 and "array(" not in text
    assert f"N = {n} samples" in text and f"t = 0 … {r.t[-1]:g} s" in text
    assert f"q, q_d, qdot, y, y_d, tau [N×{r.q.shape[1]}]" in text  # generalized forces
    assert f"lambda_, lambda_d [N×{r.lambda_.shape[1]}]" in text
    assert f"meta: {len(r.meta)} keys" in text
    assert text.startswith("Results(trolley:") or text.startswith("Results(paper:")
