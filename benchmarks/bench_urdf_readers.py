"""nhmf's URDF reader (ElementTree, :func:`nhmf.urdf.read_urdf`) beside yourdfpy (issue #24).

    python benchmarks/bench_urdf_readers.py [--quick] [--out FILE.json]

Side by side on the same files:

- the import of each reader (a fresh process each, CPU seconds);
- the read of the 20,000-link URDF of ``published_robots.py`` (a differential drive with
  20,000 fixed links): nhmf's read and checks, yourdfpy's parse alone
  (``build_scene_graph=False, load_meshes=False``) and yourdfpy with its scene graph (what
  the geometry queries need: link poses at the standing pose);
- every published robot of ``published_robots.ROBOTS`` that is installed: nhmf's read,
  nhmf's read plus the wheel geometry from the meshes (``wheels(meshes=True)``: standing
  pose, lowest points, mesh radii), yourdfpy's parse alone and yourdfpy's scene with the
  visual and collision meshes loaded (trimesh), and whether each reader reads the file;
- which of the checks nhmf makes each reader makes: a small URDF with one defect each,
  read by both ("refused" = an exception, or ``validate()`` False for yourdfpy's parse).

yourdfpy 0.0.56 (the lowest version the dependency allows) builds no scene graph under
numpy 2 (``float()`` of a 1-element array in its forward kinematics): its scene rows then
show that error; yourdfpy 0.0.60 builds them.

Times are CPU seconds (``time.process_time``), the best of ``--repeat`` reads after one
untimed read (the 20,000-link file: one read each); printed, written with --out, never
asserted.  ``--quick`` (what run_all.py runs, a few seconds) reads a 2,000-link file once
with each reader and one robot once, without yourdfpy's scene graph, and imports each
reader once.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))
sys.path.insert(0, str(HERE))


def _import_cpu(module: str, repeat: int) -> float:
    """CPU seconds of ``python -c 'import MODULE'`` minus a bare interpreter's (the best of
    ``repeat`` fresh processes each)."""

    def cpu(code: str) -> float:
        out = subprocess.run(
            [
                sys.executable,
                "-c",
                "import resource,sys\n"
                + code
                + "\nr=resource.getrusage(resource.RUSAGE_SELF);print(r.ru_utime+r.ru_stime)",
            ],
            capture_output=True,
            text=True,
            check=True,
        )
        return float(out.stdout.split()[-1])

    return round(min(cpu(f"import {module}") for _ in range(3)) - min(cpu("") for _ in range(3)), 3)


def _imports(quick: bool) -> dict[str, float]:
    """Import CPU seconds of each reader: fresh processes (best of 3), or with ``quick``
    yourdfpy's import in this process only (nhmf.urdf is imported already)."""
    if not quick:
        return {m: _import_cpu(m, 3) for m in ("nhmf.urdf", "yourdfpy")}
    t0 = time.process_time()
    import yourdfpy  # noqa: F401

    return {"yourdfpy (in process)": round(time.process_time() - t0, 3)}


def _best(fn: Any, repeat: int, *, warm: bool = True) -> tuple[float | None, str]:
    """(best CPU seconds of ``fn()`` over ``repeat`` calls, after one untimed call if
    ``warm``, "") or (None, the one-line error) when it raises."""
    try:
        with warnings.catch_warnings(), contextlib.redirect_stderr(io.StringIO()):
            warnings.simplefilter("ignore")
            if warm:
                fn()
            best = float("inf")
            for _ in range(repeat):
                t0 = time.process_time()
                fn()
                best = min(best, time.process_time() - t0)
        return round(best, 4), ""
    except Exception as exc:  # a reader that cannot read the file: say why
        return None, f"{type(exc).__name__}: {str(exc).splitlines()[0][:160] if str(exc) else ''}"


def _yourdfpy(path: Path, *, scene: bool) -> Any:
    import yourdfpy

    return yourdfpy.URDF.load(
        str(path),
        build_scene_graph=scene,
        load_meshes=scene,
        build_collision_scene_graph=scene,
        load_collision_meshes=scene,
    )


def big_file(tmp: Path, *, scene: bool, links: int = 20000) -> dict[str, Any]:
    """The 20,000-link URDF of published_robots.py (``links`` fixed links on the drive),
    read by each reader once (both imported first, untimed)."""
    import yourdfpy  # noqa: F401

    from conftest import drive_xml
    from nhmf.urdf import read_urdf

    extra = "".join(
        f"<link name='f{k}'/><joint name='fj{k}' type='fixed'><parent link='base'/>"
        f"<child link='f{k}'/></joint>"
        for k in range(links)
    )
    p = tmp / "big.urdf"
    p.write_text(f"<robot name='big'>{drive_xml()}{extra}</robot>")
    row: dict[str, Any] = {"fixed_links": links}
    row["nhmf_read_cpu_s"], _ = _best(lambda: read_urdf(p), 1, warm=False)
    row["yourdfpy_parse_cpu_s"], why = _best(lambda: _yourdfpy(p, scene=False), 1, warm=False)
    if why:
        row["yourdfpy_parse_error"] = why
    if scene:
        row["nhmf_read_and_wheels_cpu_s"], _ = _best(lambda: read_urdf(p).wheels(), 1, warm=False)
        row["yourdfpy_scene_cpu_s"], why = _best(lambda: _yourdfpy(p, scene=True), 1, warm=False)
        if why:
            row["yourdfpy_scene_error"] = why
    return row


def robots(names: list[str], repeat: int, *, scene: bool = True) -> list[dict[str, Any]]:
    """Each installed published robot read by both readers (CPU seconds, or the error)."""
    from nhmf.robots import resolve
    from nhmf.urdf import read_urdf

    rows = []
    for name in names:
        try:
            path = Path(resolve(name))
        except Exception as exc:  # not installed here
            rows.append({"robot": name, "skipped": f"{type(exc).__name__}: {exc}"[:160]})
            continue
        row: dict[str, Any] = {"robot": name, "file": path.name}
        cases = {
            "nhmf_read": lambda p=path: read_urdf(p),
            "nhmf_read_and_mesh_wheels": lambda p=path: read_urdf(p).wheels(meshes=True),
            "yourdfpy_parse": lambda p=path: _yourdfpy(p, scene=False),
            "yourdfpy_scene_with_meshes": lambda p=path: _yourdfpy(p, scene=True),
        }
        if not scene:
            del cases["yourdfpy_scene_with_meshes"]
        for key, fn in cases.items():
            row[f"{key}_cpu_s"], why = _best(fn, repeat)
            if why:
                row[f"{key}_error"] = why
        rows.append(row)
    return rows


def _checks_cases() -> dict[str, str]:
    """One defect per URDF (the checks of nhmf.urdf.read_urdf), on the drive of conftest."""
    from conftest import drive_xml, joint_xml, link_xml

    good = drive_xml()

    def robot(body: str, head: str = "") -> str:
        return f"{head}<robot name='r'>{body}</robot>"

    return {
        "well-formed drive (accepted by both)": robot(good),
        "malformed XML": robot(good)[:-9],
        "DOCTYPE with an entity": robot(good, "<!DOCTYPE robot [<!ENTITY m '5'>]>"),
        "leftover xacro ${...}": robot(good.replace("mass value='5.0'", "mass value='${m}'")),
        "NaN in a joint origin": robot(good.replace("xyz='0 0.2 0'", "xyz='nan 0.2 0'", 1)),
        "negative mass": robot(good.replace("mass value='5.0'", "mass value='-5.0'")),
        "indefinite inertia": robot(good.replace("ixx='0.01'", "ixx='-1'", 1)),
        "duplicate link name": robot(good + link_xml("wl")),
        "joint names an unknown link": robot(good + joint_xml("j", "base", "nowhere")),
        "two root links": robot(good + link_xml("stray")),
        "link with two parent joints": robot(good + joint_xml("again", "base", "wl")),
        "kinematic loop": robot(good + joint_xml("loop", "wl", "base")),
        "mimic of an unknown joint": robot(
            good.replace("</joint>", "<mimic joint='ghost'/></joint>", 1)
        ),
        "mesh outside the robot's folders": robot(
            good.replace(
                "<cylinder radius='0.1' length='0.04'/>",
                "<mesh filename='file:///etc/passwd.stl'/>",
                1,
            )
        ),
    }


def checks(tmp: Path) -> list[dict[str, str]]:
    """Which reader refuses each defective file (nhmf's error class, yourdfpy's outcome)."""
    import yourdfpy

    from nhmf.urdf import read_urdf

    rows = []
    for k, (what, text) in enumerate(_checks_cases().items()):
        p = tmp / f"check{k}.urdf"
        p.write_text(text)
        row = {"defect": what}
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                desc = read_urdf(p)
                if "mesh" in what:
                    desc.resolve_meshes()
            row["nhmf"] = "accepted"
        except Exception as exc:
            row["nhmf"] = f"refused ({type(exc).__name__})"
        try:
            with contextlib.redirect_stderr(io.StringIO()), warnings.catch_warnings():
                warnings.simplefilter("ignore")
                u = yourdfpy.URDF.load(str(p), build_scene_graph=False, load_meshes=False)
                ok = u.validate()
            row["yourdfpy"] = "accepted" if ok else "refused (validate() is False)"
        except Exception as exc:
            row["yourdfpy"] = f"refused ({type(exc).__name__})"
        rows.append(row)
    return rows


def run_bench(*, quick: bool) -> dict[str, Any]:
    """For run_all.py (quick: 2,000 fixed links, one robot, no yourdfpy scene, the checks)."""
    from importlib.metadata import version

    from published_robots import ROBOTS

    with tempfile.TemporaryDirectory() as tmp:
        out: dict[str, Any] = {
            "yourdfpy": version("yourdfpy"),
            "import_cpu_s": _imports(quick),
            "big": big_file(Path(tmp), scene=not quick, links=2000 if quick else 20000),
            "robots": robots(ROBOTS[:1] if quick else ROBOTS, 1 if quick else 3, scene=not quick),
            "checks": checks(Path(tmp)),
        }
    print(f"yourdfpy {out['yourdfpy']}; URDF readers, import CPU [s]: {out['import_cpu_s']}")
    print(f"{out['big']['fixed_links']:,} fixed links, CPU [s]: {out['big']}")
    for row in out["robots"]:
        print(json.dumps(row))
    for row in out["checks"]:
        print(f"  {row['defect']:<38} nhmf: {row['nhmf']:<40} yourdfpy: {row['yourdfpy']}")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="no scene of the big file, 2 robots")
    ap.add_argument("--out", default=None, help="write the numbers as JSON here")
    args = ap.parse_args()
    out = run_bench(quick=args.quick)
    if args.out:
        Path(args.out).write_text(json.dumps(out, indent=1) + "\n")
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
