"""Regenerate every image under docs/ from the code.

    python docs/make_images.py            # run each image's command, keep its data, draw it
    python docs/make_images.py --redraw   # draw every image again from the kept data
    python docs/make_images.py --only sweep_paper.png

Each image of :data:`IMAGES` has a recipe: the command that makes its data (as a user
would type it) and the function of :mod:`nhmf.plots` that draws it.  The data an image is
drawn from is kept small in ``docs/data/`` (the sweep rows the figure uses; the MuJoCo runs
cut to the samples the figure draws, :func:`nhmf.plots.decimate`), and ``docs/images.json``
records, per image, its command, the SHA-256 of its data and of the PNG.  The paper's
Fig. 3 is drawn from a fresh simulation (20 s, a fraction of a second compiled), so its
test checks the simulation too.

``tests/test_docs_images.py`` draws every image again (from ``docs/data/``, Fig. 3 from a
new run) and compares its pixels with the committed PNG: a change of the figure code that
changes an image fails it until this script is run.  Regenerating the data takes a few
minutes (the paper sweep is 800 runs); ``--redraw`` a few seconds.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import io
import json
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

DOCS = Path(__file__).resolve().parent
DATA = DOCS / "data"
MANIFEST = DOCS / "images.json"

#: image name -> its command (what a user types to make the data) and its data files
IMAGES: dict[str, dict[str, Any]] = {
    "fig3_errors.png": {
        "command": ["paper"],
        "data": [],
        "what": "Fig. 3 of `nhmf paper` (20 s, semi-implicit at 1 ms)",
    },
    "sweep_paper.png": {
        "command": ["sweep", "--config", "experiments/sweep-paper.toml", "--workers", "2"],
        "data": ["sweep_paper.csv"],
        "what": "final error against m and I_o, 200 sets x 4 controllers",
    },
    "sweep_mujoco_friction.png": {
        "command": [
            "sweep",
            "diffdrive",
            "--plant",
            "mujoco",
            "--samples",
            "6",
            "--t-end",
            "20",
            "--workers",
            "1",
        ],
        "data": ["sweep_mujoco_friction.csv"],
        "what": "final error against the friction coefficient on MuJoCo, per controller",
    },
    "mujoco_tiago_circle.png": {
        "command": ["run", "tiago", "--trajectory", "circle", "--plant", "mujoco"],
        "native": ["run", "tiago", "--trajectory", "circle"],
        "data": ["mujoco_tiago_circle.npz"],
        "what": "tiago on the 1 m circle, nhmf's plant and MuJoCo: path, λ, slip",
    },
}

#: the columns of a sweep's rows that its figure draws
SWEEP_COLUMNS = ("sample", "controller", "final_error")
#: sample bins of the kept MuJoCo runs (finer than each of the figure's panels' pixel columns)
OVERLAY_BINS = 600


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _cli(argv: list[str]) -> None:
    from nhmf.cli import main

    print("nhmf " + " ".join(argv), file=sys.stderr)
    if main([*argv, "--force"]) != 0:
        raise SystemExit(f"nhmf {' '.join(argv)} failed")


# ------------------------------------------------------------------ the data
def produce(name: str, tmp: Path) -> None:
    """Run the command of image ``name`` into ``tmp`` and keep its data in ``docs/data``."""
    recipe = IMAGES[name]
    DATA.mkdir(exist_ok=True)
    out = tmp / name
    if name == "fig3_errors.png":
        return  # drawn from a fresh run: nothing to keep
    if recipe["command"][0] == "sweep":
        _cli([*recipe["command"], "--no-figures", "--out", str(out)])
        with open(out / "sweep.csv", newline="") as fh:
            rows = list(csv.DictReader(fh))
        from nhmf.sweep import parameter_columns

        keep = [*SWEEP_COLUMNS, *parameter_columns(rows)]
        text = io.StringIO()
        writer = csv.DictWriter(text, fieldnames=keep, extrasaction="ignore", lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
        (DATA / recipe["data"][0]).write_text(text.getvalue())
        return
    _cli([*recipe["command"], "--no-figures", "--out", str(out / "mujoco")])
    _cli([*recipe["native"], "--no-figures", "--out", str(out / "nhmf")])
    from nhmf.plants.mujoco import series
    from nhmf.plots import decimate
    from nhmf.results import Results

    mj = Results.read(out / "mujoco" / "run")
    nat = Results.read(out / "nhmf" / "run")
    slip = series(mj)["slip"]
    a = np.column_stack([mj.q[:, :2], mj.q_d[:, :2], mj.lambda_[:, :1], slip])
    keep = decimate(a, bins=OVERLAY_BINS)
    k_nat = decimate(np.column_stack([nat.q[:, :2], nat.lambda_[:, :1]]), bins=OVERLAY_BINS)
    mjm = mj.meta["mujoco"]
    meta = {
        "system": mj.meta.get("system"),
        "trajectory": mj.meta.get("trajectory"),
        "friction": mjm["settings"]["friction"],
        "slip_rows": list(mjm["slip_rows"]),
    }
    np.savez_compressed(
        DATA / recipe["data"][0],
        t=mj.t[keep],
        q=mj.q[keep, :2],
        q_d=mj.q_d[keep, :2],
        lam=mj.lambda_[keep, :1],
        slip=slip[keep],
        native_t=nat.t[k_nat],
        native_q=nat.q[k_nat, :2],
        native_lam=nat.lambda_[k_nat, :1],
        meta=np.array(json.dumps(meta)),
    )


def _rows(path: Path) -> list[dict[str, Any]]:
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    out = []
    for r in rows:
        row: dict[str, Any] = {"controller": r["controller"]}
        for k, v in r.items():
            if k != "controller":
                row[k] = float(v) if v not in ("", "nan", "inf") else float(v or "nan")
        out.append(row)
    return out


# ------------------------------------------------------------------ the drawings
def draw(name: str) -> Any:
    """The figure of image ``name``, drawn by :mod:`nhmf.plots` from its kept data (Fig. 3
    from a fresh run of the paper's simulation)."""
    from types import SimpleNamespace

    from nhmf import plots

    recipe = IMAGES[name]
    if name == "fig3_errors.png":
        from nhmf import paper

        return plots.fig3_errors(paper.simulate())
    if recipe["command"][0] == "sweep":
        from nhmf.sweep import parameter_columns

        rows = _rows(DATA / recipe["data"][0])
        title = {
            "sweep_paper.png": "paper sweep: 200 parameter sets (seed 2003), 10 s each",
            "sweep_mujoco_friction.png": "diffdrive on MuJoCo: 6 friction coefficients 0.05-1.5",
        }[name]
        return plots.sweep_figure(rows, parameter_columns(rows), title=title)
    with np.load(DATA / recipe["data"][0], allow_pickle=False) as d:
        meta = json.loads(str(d["meta"]))
        mj = SimpleNamespace(
            t=d["t"],
            q=d["q"],
            q_d=d["q_d"],
            lambda_=d["lam"],
            meta={
                "system": meta["system"],
                "trajectory": meta["trajectory"],
                "mujoco": {
                    "settings": {"friction": meta["friction"]},
                    "slip_rows": meta["slip_rows"],
                    "slip": d["slip"],
                    "normal_force": np.zeros(len(d["t"])),
                },
            },
        )
        native = SimpleNamespace(t=d["native_t"], q=d["native_q"], lambda_=d["native_lam"])
    return plots.plants_overlay(native, mj)


def pixels(fig: Any) -> np.ndarray:
    """The RGB pixels ``fig`` draws (what its PNG holds)."""
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()


def write(name: str) -> dict[str, Any]:
    """Draw image ``name`` into ``docs/`` and return its manifest entry."""
    from nhmf import plots

    (path,) = plots.save_figure(draw(name), DOCS / Path(name).stem, formats=("png",))
    recipe = IMAGES[name]
    return {
        "command": "nhmf " + " ".join(recipe["command"]),
        **({"native": "nhmf " + " ".join(recipe["native"])} if "native" in recipe else {}),
        "what": recipe["what"],
        "data": {f: _sha(DATA / f) for f in recipe["data"]},
        "png_sha256": _sha(path),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--redraw", action="store_true", help="draw from docs/data only")
    ap.add_argument("--only", action="append", choices=sorted(IMAGES), help="this image only")
    args = ap.parse_args(argv)
    import matplotlib

    names = args.only or list(IMAGES)
    manifest = json.loads(MANIFEST.read_text()) if MANIFEST.exists() else {}
    manifest = {k: v for k, v in manifest.items() if k in IMAGES}
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            if not args.redraw:
                produce(name, Path(tmp))
            manifest[name] = write(name)
            print(f"wrote docs/{name}", file=sys.stderr)
    manifest["_matplotlib"] = matplotlib.__version__
    MANIFEST.write_text(json.dumps(dict(sorted(manifest.items())), indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
