"""Shared fixtures: every bundled robot and tiago (non-wheel joints locked)."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from nhmf import model as nm
from nhmf import robots

#: Every robot the model-layer identities must hold for.
ROBOT_CASES = [*sorted(robots.bundled()), "tiago"]


@functools.cache
def _load(name: str) -> nm.PlanarBaseModel:
    return nm.load(name, base_only=(name == "tiago"))


@pytest.fixture(params=ROBOT_CASES)
def robot(request: pytest.FixtureRequest) -> nm.PlanarBaseModel:
    """Each robot of ROBOT_CASES, loaded once per session (shared read-only)."""
    return _load(request.param)


@pytest.fixture
def trolley() -> nm.PlanarBaseModel:
    return _load("trolley")


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20030201)


def random_state(
    model: nm.PlanarBaseModel, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """A random world-frame (q, q̇), θ and joint angles spanning several turns."""
    q = rng.uniform(-3.0, 3.0, model.n)
    q[2:] = rng.uniform(-7.0, 7.0, model.n - 2)
    return q, rng.normal(size=model.n)


@pytest.fixture
def full_disk(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every file opened with ``os.fdopen`` (how nhmf writes) fails to write: ENOSPC."""
    import errno
    import os

    real = os.fdopen

    class Full:
        def __init__(self, fh: object) -> None:
            self._fh = fh

        def write(self, data: object) -> int:
            raise OSError(errno.ENOSPC, "No space left on device")

        def __getattr__(self, name: str) -> object:
            return getattr(self._fh, name)

        def __enter__(self) -> Full:
            return self

        def __exit__(self, *exc: object) -> None:
            self._fh.close()  # type: ignore[attr-defined]

    monkeypatch.setattr(os, "fdopen", lambda *a, **kw: Full(real(*a, **kw)))
