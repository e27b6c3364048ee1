"""The images under docs/ are the ones the code draws today (``docs/make_images.py``).

Every PNG under docs/ has a recipe in ``docs/make_images.py``; each is drawn again (from
the data kept in ``docs/data/``, Fig. 3 from a new run of the paper's simulation) and its
pixels compared with the committed file.  A figure change that changes an image fails here
until ``python docs/make_images.py --redraw`` (or the full script) is run.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("matplotlib")

DOCS = Path(__file__).resolve().parents[1] / "docs"


@functools.cache
def make_images():
    spec = importlib.util.spec_from_file_location("make_images", DOCS / "make_images.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@functools.cache
def manifest() -> dict:
    return json.loads((DOCS / "images.json").read_text())


def test_every_image_under_docs_has_a_recipe_and_an_entry():
    pngs = {p.name for p in DOCS.glob("*.png")}
    entries = {k for k in manifest() if not k.startswith("_")}
    assert pngs == set(make_images().IMAGES) == entries


@pytest.mark.parametrize("name", sorted(make_images().IMAGES))
def test_the_committed_image_is_the_one_the_code_draws_today(name):
    from PIL import Image

    mi = make_images()
    entry = manifest()[name]
    for file, sha in entry["data"].items():  # the data it was drawn from, unchanged
        assert hashlib.sha256((mi.DATA / file).read_bytes()).hexdigest() == sha, file
    committed = np.asarray(Image.open(DOCS / name).convert("RGB")).astype(int)
    drawn = mi.pixels(mi.draw(name)).astype(int)
    stale = f"docs/{name} is stale: run python docs/make_images.py --redraw"
    assert drawn.shape == committed.shape, stale
    off = np.abs(drawn - committed).max(axis=-1) > 64
    assert off.mean() < 1e-4, f"{stale} ({off.sum()} pixels differ)"


def test_a_changed_figure_is_caught(monkeypatch):
    """What the test above guards against: a label changed in the figure code."""
    from nhmf import plots

    mi = make_images()
    name = "sweep_mujoco_friction.png"
    before = mi.pixels(mi.draw(name))
    monkeypatch.setitem(plots._PARAMETER_NAMES, "friction", "friction [1]")
    after = mi.pixels(mi.draw(name))
    assert (np.abs(after.astype(int) - before.astype(int)).max(axis=-1) > 64).mean() > 1e-4
