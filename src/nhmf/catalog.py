"""What robots nhmf can find, and what it makes of each (``nhmf robots``).

Above :mod:`nhmf.robots` (finding files) and :mod:`nhmf.bases` (reading their wheels),
so that neither has to import the other.
"""

from __future__ import annotations

from pathlib import Path


def listing(
    *,
    packages: bool = True,
    builtins: tuple[str, ...] = (),
    skip: tuple[str, ...] = ("random_urdfs",),
) -> list[str]:
    """The lines of ``nhmf robots``: every robot nhmf can find by name (bundled,
    example-robot-data names, and with ``packages`` ``PACKAGE:NAME`` of the installed
    :data:`URDF_PACKAGES`), with its kind (``differential``, ``skid-steer``,
    ``car-like``) or the reason ``nhmf run`` refuses it (the refusal's first words).
    ``builtins`` (the built-in systems) are listed first; a bundled URDF that is a
    built-in's model is listed as that.  Files in folders named in ``skip``
    (pybullet_data's 1,000 random objects) are counted, not listed."""
    import warnings

    from .bases import classify
    from .errors import NhmfError
    from .robots import (
        EXAMPLE_ROBOT_DATA,
        URDF_PACKAGES,
        bundled,
        package_folder,
        package_urdfs,
    )
    from .urdf import read_urdf

    entries: list[tuple[str, Path]] = [(n, p) for n, p in bundled().items()]
    for name, rel in EXAMPLE_ROBOT_DATA.items():
        folder = package_folder("example-robot-data")
        if folder is not None and (folder / rel).is_file():
            entries.append((name, folder / rel))
    hidden: dict[str, int] = {}
    if packages:
        for pkg in URDF_PACKAGES:
            for name, path in package_urdfs(pkg).items():
                if any(part in skip for part in path.parts):
                    hidden[pkg] = hidden.get(pkg, 0) + 1
                    continue
                entries.append((f"{pkg}:{name}", path))
    rows = [(name, "built-in system") for name in builtins]
    for name, path in entries:
        if name.replace("_", "-") in builtins:
            continue  # `nhmf run NAME` takes the built-in system
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                kind = classify(read_urdf(path))[0].kind
        except NhmfError as exc:
            kind = "refused: " + _reason(str(exc), str(path))
        rows.append((name, kind))
    width = min(40, max((len(n) for n, _ in rows), default=10))
    lines = [f"{n:<{width}}  {k}" for n, k in rows]
    absent = [p for p in URDF_PACKAGES if package_folder(p) is None]
    if absent:
        lines.append("not installed: " + ", ".join(absent))
    for pkg, count in hidden.items():
        lines.append(
            f"({count} more {pkg} files in {', '.join(skip)} folders: objects, not robots)"
        )
    return lines


def _reason(message: str, path: str) -> str:
    """A refusal's reason without the file name, cut at its first clause."""
    text = message.split(": ", 1)[1] if message.startswith(path) or ": " in message else message
    for stop in ("; ", " (", ": "):
        if stop in text[12:]:
            text = text[: 12 + text[12:].index(stop)]
    return text
