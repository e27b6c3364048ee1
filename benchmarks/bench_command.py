"""The whole command as a user runs it: `nhmf paper` and `nhmf run tiago --trajectory circle`,
each with its figures and with `--no-figures`, in alternating pairs (so that load on a
shared machine hits both alike); wall and CPU time of the child process, and the ratio.

    python benchmarks/bench_command.py [--pairs 3] [--tiago] [--against CHECKOUT] [--out FILE.json]

Each run writes into a fresh temporary folder (`--out DIR --force`), with a warm cache
(one untimed run first).  Prints a table (the ratio of the medians and, in brackets, the
median of each pair's ratio) and, with --out, writes the numbers as JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

COMMANDS = {
    "paper": ["paper"],
    "tiago": ["run", "tiago", "--trajectory", "circle"],
}


def timed(argv: list[str], src: Path | None = None) -> tuple[float, float]:
    """(wall, CPU) seconds of ``python -m nhmf.cli ARGV`` in a child process (with the
    package of the checkout folder ``src`` if given, else the installed one)."""
    env = {**os.environ, "MPLBACKEND": "Agg"}
    if src is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(src), env.get("PYTHONPATH", "")]).rstrip(
            os.pathsep
        )
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "nhmf.cli", *argv], check=True, stdout=subprocess.DEVNULL, env=env
    )
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def measure(name: str, pairs: int) -> dict[str, object]:
    base = COMMANDS[name]
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        timed([*base, "--t-end", "1", "--no-figures", "--out", str(out / "warm")])
        rows: dict[str, list[tuple[float, float]]] = {"figures": [], "no-figures": []}
        for _ in range(pairs):
            rows["figures"].append(timed([*base, "--out", str(out / "f"), "--force"]))
            rows["no-figures"].append(
                timed([*base, "--no-figures", "--out", str(out / "n"), "--force"])
            )
    med = {
        k: {
            "wall_s": statistics.median(w for w, _ in v),
            "cpu_s": statistics.median(c for _, c in v),
        }
        for k, v in rows.items()
    }
    return {
        "command": "nhmf " + " ".join(base),
        "pairs": rows,
        "median": med,
        "ratio_wall": med["figures"]["wall_s"] / med["no-figures"]["wall_s"],
        "ratio_cpu": med["figures"]["cpu_s"] / med["no-figures"]["cpu_s"],
        # the median of each pair's ratio (the two runs of a pair share the machine's load)
        "ratio_cpu_paired": statistics.median(
            f[1] / n[1] for f, n in zip(rows["figures"], rows["no-figures"], strict=True)
        ),
    }


def against(name: str, pairs: int, other: Path) -> dict[str, object]:
    """The command ``name`` with its figures, the installed nhmf (this checkout, for an
    editable install) against the package in ``other`` (a checkout: its ``src`` folder
    goes first on ``PYTHONPATH``), in alternating pairs, each run also without figures;
    CPU seconds and the median of the pairs' ratios (other / this)."""
    base = COMMANDS[name]
    src = other / "src"
    if not (src / "nhmf" / "__init__.py").is_file():
        raise SystemExit(f"--against {other}: no src/nhmf/__init__.py there")
    rows: dict[str, list[float]] = {k: [] for k in ("this", "other", "this-n", "other-n")}
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        for who in (None, src):  # warm both caches
            timed([*base, "--t-end", "1", "--out", str(out / "warm"), "--force"], who)
        for _ in range(pairs):
            for key, who, extra in (
                ("this", None, []),
                ("other", src, []),
                ("this-n", None, ["--no-figures"]),
                ("other-n", src, ["--no-figures"]),
            ):
                rows[key].append(timed([*base, *extra, "--out", str(out / key), "--force"], who)[1])
    return {
        "command": "nhmf " + " ".join(base),
        "against": str(other),
        "cpu_s": rows,
        "median_cpu_s": {k: statistics.median(v) for k, v in rows.items()},
        "figures_other_over_this_paired": statistics.median(
            o / t for o, t in zip(rows["other"], rows["this"], strict=True)
        ),
        "ratio_this_paired": statistics.median(
            f / n for f, n in zip(rows["this"], rows["this-n"], strict=True)
        ),
        "ratio_other_paired": statistics.median(
            f / n for f, n in zip(rows["other"], rows["other-n"], strict=True)
        ),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", type=int, default=3)
    ap.add_argument("--tiago", action="store_true", help="also nhmf run tiago (40 s of motion)")
    ap.add_argument("--out", default=None, help="write the numbers as JSON here")
    ap.add_argument(
        "--against",
        type=Path,
        default=None,
        metavar="CHECKOUT",
        help="also compare nhmf paper, in alternating runs, with the package of another "
        "checkout (e.g. a git worktree of an older commit)",
    )
    args = ap.parse_args()
    results: dict[str, Any] = {
        "machine": {
            "cpus": os.cpu_count(),
            "platform": platform.platform(),
            "python": platform.python_version(),
            "load_average": os.getloadavg(),
        },
        "runs": [measure("paper", args.pairs)],
    }
    if args.tiago:
        results["runs"].append(measure("tiago", max(1, args.pairs // 3)))
    print(
        f"{'command':<40} {'figures wall/CPU [s]':>22} {'--no-figures wall/CPU [s]':>27} "
        "ratio wall/CPU (CPU, median of the pairs' ratios)"
    )
    for r in results["runs"]:
        f, n = r["median"]["figures"], r["median"]["no-figures"]
        print(
            f"{r['command']:<40} {f['wall_s']:>10.2f} / {f['cpu_s']:<9.2f} "
            f"{n['wall_s']:>13.2f} / {n['cpu_s']:<11.2f} {r['ratio_wall']:.2f} / "
            f"{r['ratio_cpu']:.2f} ({r['ratio_cpu_paired']:.2f})"
        )
    if args.against is not None:
        a = against("paper", args.pairs, args.against)
        results["against"] = a
        m = a["median_cpu_s"]
        assert isinstance(m, dict)
        print(
            f"nhmf paper, CPU [s]: the installed nhmf {m['this']:.2f} with figures, "
            f"{m['this-n']:.2f} without (paired ratio {a['ratio_this_paired']:.2f}); "
            f"{args.against}: {m['other']:.2f}, {m['other-n']:.2f} "
            f"({a['ratio_other_paired']:.2f}); its figures run / this one's "
            f"{a['figures_other_over_this_paired']:.2f} (paired)"
        )
    if args.out:
        Path(args.out).write_text(json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
