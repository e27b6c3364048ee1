"""What every command shares: the options of a URDF base and of the loop, the checks made
before any work (:func:`preflight`), writing results and playback."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from contextvars import ContextVar
from pathlib import Path
from typing import Any

from ..robots import BUILTIN_SYSTEMS as SYSTEMS  # light: --help imports nothing heavy

#: named trajectories (``nhmf.run.TRAJECTORIES``)
TRAJECTORIES = ("circle", "lane-change", "figure-eight")


#: controllers a sweep compares (``nhmf.sweep.ALL_CONTROLLERS``)
CONTROLLERS = ("robust", "adaptive", "computed-torque", "kinematic-pd")
#: ``--controller`` choices: CONTROLLERS and the short names of
#: ``nhmf.baselines.CONTROLLER_ALIASES`` (pd)
CONTROLLER_CHOICES = ("robust", "adaptive", "computed-torque", "pd", "kinematic-pd")

#: whether the command runs as the nhmf program itself (main() of sys.argv, set by
#: :func:`nhmf.cli.main`), not called from Python: only then does a command tune the
#: process' garbage collector
PROGRAM: ContextVar[bool] = ContextVar("nhmf_program", default=False)

#: the exit status of a run that failed on the way (diverged, left the chart) and kept
#: its results up to the failure (0: done; 2: refused, nothing run; 130: Ctrl-C)
EXIT_RUN_FAILED = 3


def gain_arg(text: str) -> tuple[str, Any]:
    """--gain NAME=V (:func:`nhmf.controller.parse_gain`), checked as it is read."""
    from ..controller import parse_gain
    from ..errors import SettingError

    try:
        return parse_gain(text)
    except SettingError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def offset_arg(text: str) -> tuple[float, ...]:
    """--offset X,Y,THETA[,PHI]: numbers, finite (their count is checked against the
    system before any work)."""
    import math

    try:
        values = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--offset expects X,Y,THETA (m, m, rad; a car: X,Y,THETA,PHI), got {text!r}"
        ) from None
    if not all(math.isfinite(x) for x in values):
        raise argparse.ArgumentTypeError(f"--offset must be finite, got {text!r}")
    return values


def law_options(p: argparse.ArgumentParser) -> None:
    """--controller, --gain and --offset: the law and the start of a run."""
    p.add_argument(
        "--controller",
        choices=CONTROLLER_CHOICES,
        default="robust",
        help="robust: eqs. (15)-(19); adaptive: Remark 4; computed-torque: eq. (15) with the "
        "nominal model and rho = 0; pd (kinematic-pd): the kinematic law's z servoed by a "
        "PD velocity loop (default: %(default)s)",
    )
    p.add_argument(
        "--gain",
        action="append",
        type=gain_arg,
        metavar="NAME=V",
        default=None,
        help="change one gain of eqs. (15)-(19), the rest keep the system's defaults; NAME "
        "one of K_e, k0, k1, k2, k3, k_tail, rho, K_lambda, eps; V a number (K_e, K_lambda: "
        "V times I), a comma list (k_tail=1,2; K_e, K_lambda: the diagonal, K_e=5,5,1) or "
        "rows separated by ';' (K_e='2,0,0;0,2,0;0,0,1'); repeatable",
    )
    p.add_argument(
        "--offset",
        type=offset_arg,
        metavar="X,Y,THETA",
        default=None,
        help="the start off the desired path, q(0) = q_d(0) + offset [m, m, rad]; a car-like "
        "system also takes the steering angle, X,Y,THETA,PHI (default: the system's)",
    )


def gains_arg(args: argparse.Namespace) -> dict[str, Any] | None:
    """The --gain settings as a mapping (a name given twice: the last), or None."""
    from ..controller import Gains
    from ..errors import SettingError

    given = dict(getattr(args, "gain", None) or ())
    try:  # each value checked before any work (K_e positive definite, k_i > 0, ...)
        Gains().replace(**given)
    except SettingError as exc:
        raise SettingError(f"--gain: {exc}") from None
    return given or None


def check_offset(offset: Any, size: int, names: str) -> None:
    """--offset of the wrong length: one line, before any work."""
    from ..errors import SettingError

    if offset is not None and len(offset) != size:
        raise SettingError(
            f"--offset takes {size} numbers here, {names}; got {len(offset)} "
            f"({','.join(f'{x:g}' for x in offset)})"
        )


def failed_line(results: Any, out: Any) -> str:
    """The one line a command prints (on stderr) after writing a failed run's results."""
    f = results.failure or {}
    return (
        f"nhmf: error: the run failed at t = {float(f.get('t', float('nan'))):.4g} s "
        f"({f.get('kind', 'error')}): {f.get('message', '')} (its results up to "
        f"t = {float(results.t[-1]):.4g} s are in {out}/; exit status {EXIT_RUN_FAILED})"
    )


def lock_arg(text: str) -> tuple[str, float]:
    name, _, value = text.partition("=")
    try:
        return name, float(value) if value else 0.0
    except ValueError as exc:
        raise argparse.ArgumentTypeError(
            f"--lock expects NAME or NAME=VALUE, got {text!r}"
        ) from exc


def wheels_arg(text: str) -> tuple[str, str]:
    names = [t.strip() for t in text.split(",")]
    if len(names) != 2 or not all(names):
        raise argparse.ArgumentTypeError(
            f"--wheels expects two joint names, LEFT,RIGHT; got {text!r}"
        )
    return names[0], names[1]


def trajectory_arg(text: str) -> str:
    """--trajectory: a named trajectory, or a CSV file (a path ending in .csv, or a file)."""
    if text in TRAJECTORIES or text.lower().endswith(".csv") or Path(text).is_file():
        return text
    raise argparse.ArgumentTypeError(
        f"invalid choice: {text!r} (choose from {', '.join(TRAJECTORIES)}, or a CSV file "
        "with columns t,x,y[,theta] or x,y)"
    )


def sampled_path(args: argparse.Namespace) -> Any:
    """The sampled path of ``--trajectory FILE`` (``--speed`` for x,y waypoints), read and
    checked before anything runs; None for a named trajectory."""
    if args.trajectory in TRAJECTORIES:
        return None
    from ..errors import SettingError
    from ..trajectory import PathSamples

    if args.radius is not None:
        raise SettingError(
            "--radius applies to --trajectory circle and figure-eight only, not to a file: "
            "drop --radius"
        )
    return PathSamples.read_csv(args.trajectory, speed=args.speed)


def base_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """The URDF-base options (--wheels, --wheel-radius, --track-scale, --package-dir,
    --role)."""
    out = {
        "wheels": args.wheels,
        "wheel_radius": args.wheel_radius,
        "track_scale": args.track_scale,
        "package_dirs": args.package_dir or None,
    }
    if getattr(args, "role", None):
        from ..bases import parse_roles

        out["roles"] = parse_roles(args.role)
    return out


def xacro_args(args: argparse.Namespace) -> dict[str, str]:
    """--xacro-arg NAME:=VALUE, as a mapping (checked against the file when it is read)."""
    from ..urdf import parse_xacro_args

    return parse_xacro_args(args.xacro_arg) if getattr(args, "xacro_arg", None) else {}


def base_options(p: argparse.ArgumentParser) -> None:
    """Options of every command that reads a URDF base."""
    p.add_argument(
        "--wheels",
        type=wheels_arg,
        metavar="LEFT,RIGHT",
        default=None,
        help="URDF bases: the two driven wheel joints of a differential drive (default: "
        "detected from <transmission>, <ros2_control> and <limit effort>)",
    )
    p.add_argument(
        "--wheel-radius",
        type=float,
        default=None,
        help="URDF bases: wheel radius [m]; makes a wheel whose only shape is a mesh a "
        "candidate (default: from the cylinder, sphere or mesh)",
    )
    p.add_argument(
        "--track-scale",
        type=float,
        default=1.0,
        help="URDF skid-steer bases: effective track / geometric track, like ROS's "
        "wheel_separation_multiplier (default: %(default)s)",
    )
    p.add_argument(
        "--package-dir",
        action="append",
        metavar="DIR",
        default=None,
        help="a folder holding ROS packages, for package:// meshes; repeatable (also "
        "searched: ROS_PACKAGE_PATH, the URDF's folder, example-robot-data)",
    )
    p.add_argument(
        "--role",
        action="append",
        metavar="JOINT=ROLE",
        default=None,
        help="URDF bases: set a joint's role, ROLE one of driven, steered, caster, passive, "
        "none (not a wheel); steered takes the steering joint or a wheel below it; "
        "repeatable (default: from the geometry and the file's actuation evidence)",
    )
    p.add_argument(
        "--xacro-arg",
        action="append",
        metavar="NAME:=VALUE",
        default=None,
        help=".xacro files: a value for one of the file's <xacro:arg> declarations; repeatable",
    )


def progress_printer() -> Callable[[float], None] | None:
    """A progress bar on stderr when it is a terminal (long runs), else nothing."""
    if not sys.stderr.isatty():
        return None

    def show(frac: float) -> None:
        bar = "#" * int(30 * frac)
        end = "\n" if frac >= 1.0 else ""
        print(
            f"\r  simulating [{bar:<30}] {100 * frac:5.1f}%", end=end, file=sys.stderr, flush=True
        )

    return show


def loop_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    return {
        "actuation": args.actuation,
        "integrator": args.integrator,
        "dt": args.dt,
        "t_end": args.t_end,
        "force_feedback": args.force_feedback,
        "sensor_bandwidth": args.sensor_bandwidth,
        "progress": progress_printer(),
    }


def run_reporting_warnings(fn: Callable[..., Any], *a: Any, **kw: Any) -> Any:
    import warnings

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        results = fn(*a, **kw)
    if getattr(results, "failed", False):  # NumPy's overflow notes: symptoms of the failure
        caught = [w for w in caught if not issubclass(w.category, RuntimeWarning)]
    for w in caught:
        print(f"warning: {w.message}", file=sys.stderr)
    return results


def default_out(command: str, system: str | None = None) -> Path:
    """The output folder of a command when --out is not given: ``results/paper``,
    ``results/run-<system>``, ``results/sweep-<system>`` (a URDF path: its file's stem; a
    ``PACKAGE:NAME``: NAME), so that no two commands overwrite each other's files."""
    if system is None:
        return Path("results") / command
    stem = Path(system.rpartition(":")[2]).name
    stem = stem[: -len(".urdf")] if stem.lower().endswith(".urdf") else stem
    stem = "".join(c if c.isalnum() or c in "-_." else "_" for c in stem) or "robot"
    return Path("results") / f"{command}-{stem}"


class Given(argparse.Action):
    """Store the value and remember that the option was given on the command line (in
    ``args.given``), so that an option that does not apply can be refused even when its
    value equals the default."""

    def __call__(self, parser: Any, namespace: Any, values: Any, option_string: Any = None) -> None:
        setattr(namespace, self.dest, values)
        given = set(getattr(namespace, "given", None) or ())
        namespace.given = given | {self.dest}


#: options that apply only together with others: option -> (its destination, needs one
#: of these (destination, flag) pairs)
NEEDS = {
    "--svg": ("svg", (("figures", "figures (drop --no-figures)"),)),
    "--fps": ("fps", (("html", "--html"), ("view", "--view"))),
    "--speed-factor": ("speed_factor", (("view", "--view"),)),
    "--zmq-url": ("zmq_url", (("html", "--html"), ("view", "--view"))),
    "--sensor-bandwidth": ("sensor_bandwidth", (("sensor", "--force-feedback sensor"),)),
}


#: options whose use is told by :class:`Given` (their defaults are numbers)
TRACKED = frozenset({"fps", "speed_factor", "sensor_bandwidth"})


def check_combinations(args: argparse.Namespace) -> None:
    """Refuse, with one line, an option that does not apply to the others given (e.g.
    ``--svg`` with ``--no-figures``, ``--fps`` without ``--html`` or ``--view``)."""
    from ..errors import SettingError

    given = getattr(args, "given", None) or set()
    present = {
        "figures": not args.no_figures,
        "html": bool(args.html),
        "view": bool(args.view),
        "sensor": getattr(args, "force_feedback", None) == "sensor",
    }
    for flag, (dest, needs) in NEEDS.items():
        if dest in TRACKED:
            used = dest in given
        else:
            used = getattr(args, dest, None) not in (None, False)
        if not used:
            continue
        if not any(present[what] for what, _ in needs):
            wanted = " or ".join(name for _, name in needs)
            raise SettingError(f"{flag} applies only with {wanted}: drop {flag}")


def result_files(out: Path, name: str) -> list[Path]:
    """The files of results ``name`` (``paper.json`` -> ``paper.npz``, ``paper.json``)."""
    from ..results import files

    return list(files(out / name))


def preflight(args: argparse.Namespace, name: str, t_end: float) -> Path:
    """Check every output and the numbers that are cheap to check before anything is
    simulated: options that do not apply together (:func:`check_combinations`), --out (a
    folder that can hold files, taken for this command alone: :class:`nhmf.outputs.
    OutputFolder`), --html (a file that can be written, and not one of the run's own),
    files there that would be overwritten (``NAME.npz``, ``NAME.json``, the figures;
    refused without --force, and a file nhmf did not write always), --fps,
    --speed-factor, --radius, --speed, and the recorded samples against --max-memory.
    The folder is held until the command ends (``args.cleanup``)."""
    from .. import _checks
    from .._files import prepare_file
    from ..errors import ExistingResultsError, OutputError
    from ..outputs import LOCK, MANIFEST, OutputFolder
    from ..simulate import SimOptions, check_memory

    for opt in ("fps", "speed_factor", "max_memory", "radius", "speed"):
        value = getattr(args, opt, None)
        if value is not None:
            _checks.positive(value, "--" + opt.replace("_", "-"))
    check_combinations(args)
    # the smallest system (n = 3): a lower bound, the run checks its own estimate again
    check_memory(SimOptions(t_end=t_end, dt=args.dt, max_memory=args.max_memory * 1e9))
    folder = args.cleanup.enter_context(OutputFolder(args.out, "--out", force=args.force))
    out = folder.path
    targets, args.targets = output_files(args, out, name)
    args.output = folder
    if args.html:
        html = prepare_file(args.html, "--html")
        if html.resolve().parent == out.resolve():
            if html.name in {t.name for t in targets} or html.name in (MANIFEST, LOCK):
                raise OutputError(
                    str(html), "--html names one of the run's own files: give another name"
                )
            targets = [*targets, out / html.name]
        elif html.exists() and not args.force:
            raise ExistingResultsError(
                str(html.parent), [html.name], "pass --force to overwrite it"
            )
    folder.claim(targets)
    return out


def output_files(args: argparse.Namespace, out: Path, name: str) -> tuple[list[Path], list[Path]]:
    """(the files the command will write into ``out``, every file a command of its kind
    may write there): the results ``name``, ``config.toml`` of a run, and the figures in
    every format (with --no-figures they are in the second list only: an earlier run's
    figures are removed, with --force, and none is written)."""
    from ..plots import ARM_FIGURES, FIGURES

    results = result_files(out, name)
    if name == "run.json":
        results.append(out / "config.toml")
    # every format a figure may have: an SVG of an earlier --svg run is results too
    stems = [*FIGURES, *(["plants_overlay"] if getattr(args, "plant", "nhmf") == "mujoco" else [])]
    arm = [*ARM_FIGURES] if getattr(args, "arm", None) else []  # a run with an arm writes them

    def files(names: list[str]) -> list[Path]:
        return [out / f"{stem}.{fmt}" for stem in names for fmt in ("png", "svg")]

    figures = files(stems + arm)
    return (results if args.no_figures else results + figures), results + files(
        [*stems, *ARM_FIGURES]
    )


def memory_budget(args: argparse.Namespace) -> Any:
    from ..simulate import memory_budget

    return memory_budget(args.max_memory * 1e9)


def write_results(
    results: Any,
    out: Path,
    name: str,
    *,
    figures: bool,
    json_arrays: bool = False,
    svg: bool = False,
) -> list[Path]:
    """Write the results ``name`` (``paper.json`` -> ``paper.npz`` with the arrays and
    ``paper.json`` with meta and summary; the arrays in the JSON too with --json) and,
    unless --no-figures, the figures (PNG; SVG too with --svg); the paths written."""
    from .. import report

    results.meta["summary"] = report.summary(results)
    written = results.write(out / name, json_arrays=json_arrays)
    if figures:
        import gc

        from ..plots import lean_matplotlib_import, write_figures

        program, collecting = PROGRAM.get(), gc.isenabled()
        if program:  # the objects so far (numpy, Pinocchio, the results) into the
            # collector's permanent generation: importing matplotlib and drawing allocate
            # enough for a full collection, which would walk them all (0.1 s, issue #30);
            # and no collection while drawing (the young collections walk matplotlib's
            # new modules and artists: 30 ms), its objects frozen after it
            gc.freeze()
            gc.disable()
        try:
            lean_matplotlib_import()  # this process draws figures only (no 3-D, no help())
            written += write_figures(results, out, formats=("png", "svg") if svg else ("png",))
        finally:
            if program:
                gc.freeze()
                if collecting:
                    gc.enable()
    return written


def finish(args: argparse.Namespace, text: str, written: Sequence[Path]) -> None:
    """End a command that wrote into its --out folder: record what it wrote in the
    folder's manifest (removing what an earlier run of nhmf wrote there that this one did
    not write again), then print ``text`` and where the files are.  Everything is on
    disk before anything is printed, so a reader that leaves early (``| head``) loses
    nothing."""
    folder = args.output
    folder.commit(written, replaceable=args.targets)
    out = folder.path
    lines = [text] if text else []
    lines.append("wrote: " + ", ".join(str(p) for p in written if p.suffix != ".html"))
    if folder.removed:
        lines.append("removed the earlier run's files: " + ", ".join(folder.removed))
    lines.append(f"results in {out}/")
    print("\n".join(lines), flush=True)


def robot_options(args: argparse.Namespace) -> dict[str, Any]:
    """The options of :func:`nhmf.robot.read_robot` (:func:`base_kwargs`, --wheel-model and
    --lock) of a command that runs a URDF base."""
    return {
        **base_kwargs(args),
        "wheel_model": args.wheel_model,
        "lock": dict(args.lock) if args.lock else None,
        "xacro_args": xacro_args(args) or None,
        "joint_friction": getattr(args, "joint_friction", "model"),
        **({"arm": tuple(args.arm)} if getattr(args, "arm", None) else {}),
    }


def write_html(results: Any, args: argparse.Namespace, model: Any = None) -> tuple[Any, str]:
    """--html FILE: the self-contained Meshcat animation (``model``: the model the results
    were computed on; default loaded again from ``results.meta``), and the line that
    tells of it; (None, "") without --html."""
    if not args.html:
        return None, ""
    from .. import viz

    robot = model if model is not None else viz.robot_of(results)
    dirs = results.meta.get("package_dirs")
    with viz.Playback(robot, results, zmq_url=args.zmq_url, package_dirs=dirs) as pb:
        path = pb.write_html(args.html, fps=args.fps)
        frames = len(pb.frames(args.fps))
    return path, (
        f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB, {frames} frames; open it in a "
        "browser, no server needed)"
    )


def view(results: Any, args: argparse.Namespace, model: Any = None) -> None:
    """--view: play the run live in a Meshcat viewer until Ctrl-C (after everything is
    written: the folder is released first)."""
    if not args.view:
        return
    from .. import viz

    args.output.release()
    robot = model if model is not None else viz.robot_of(results)
    dirs = results.meta.get("package_dirs")
    with viz.Playback(robot, results, zmq_url=args.zmq_url, package_dirs=dirs) as pb:
        print(f"Meshcat viewer: {pb.url}  (Ctrl-C to stop)", flush=True)
        pb.play(speed=args.speed_factor, fps=args.fps, hold=True)


def refuse_settings_with_config(args: argparse.Namespace, command: str, dests: Any) -> None:
    """--config repeats a run: no setting may be given beside it (one line names them)."""
    from ..errors import SettingError

    sub = args.subparser  # the command's own parser (set_defaults of its add_parser)
    flags = {a.dest: (a.option_strings or [a.metavar or a.dest])[0] for a in sub._actions}
    given = [flags[d] for d in dests.values() if getattr(args, d) != sub.get_default(d)]
    if given:
        raise SettingError(
            f"--config {args.config} repeats its {command} as written: drop "
            f"{', '.join(given)} (or edit the file)"
        )


def sha256(path: str) -> str | None:
    """The SHA-256 of the regular file ``path`` (None: not one, or unreadable; a device
    or FIFO is never read)."""
    import hashlib
    import stat

    try:
        if not stat.S_ISREG(Path(path).stat().st_mode):
            return None
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return None


def runnable_names() -> list[str]:
    """Every name ``nhmf run`` accepts besides paths and PACKAGE:NAME: the built-in systems,
    the bundled URDFs that are usable mobile bases (not a built-in's own model) and the
    example-robot-data robots."""
    from ..bases import classify
    from ..errors import NhmfError
    from ..robots import EXAMPLE_ROBOT_DATA, bundled
    from ..urdf import read_urdf

    names = list(SYSTEMS)
    for name, path in bundled().items():
        if name.replace("_", "-") in SYSTEMS:
            continue
        try:
            classify(read_urdf(path))
        except NhmfError:
            continue
        names.append(name)
    return [*names, *EXAMPLE_ROBOT_DATA]


def check_system(system: str) -> None:
    """An unknown SYSTEM: an error with "did you mean" over everything ``run`` accepts."""
    import difflib

    from ..errors import RobotFileNotFoundError, SettingError
    from ..robots import URDF_PACKAGES, resolve

    if system in SYSTEMS:
        return
    try:
        resolve(system)
        return
    except RobotFileNotFoundError as exc:
        if ":" in system and system.partition(":")[0] in URDF_PACKAGES:
            raise  # the package's own list of what it has
        pkg, colon, rest = system.partition(":")
        names = runnable_names()
        if colon:
            close = [f"{c}:{rest}" for c in difflib.get_close_matches(pkg, URDF_PACKAGES, n=3)]
        else:
            close = difflib.get_close_matches(system, names, n=3, cutoff=0.6)
        shown = ", ".join(close[:-1]) + " or " + close[-1] if len(close) > 1 else "".join(close)
        hint = f"did you mean {shown}? " if close else ""
        raise SettingError(
            f"unknown SYSTEM {system!r}: not a built-in system, robot name or file. {hint}"
            f"Built-in systems: {', '.join(SYSTEMS)}; known robot names: "
            f"{', '.join(n for n in names if n not in SYSTEMS)}; or a URDF path, or "
            f"PACKAGE:NAME with PACKAGE one of {', '.join(URDF_PACKAGES)}"
        ) from exc


def cli_value(value: Any) -> str:
    if isinstance(value, list):
        return ",".join(str(v) for v in value) if value else "(none)"
    if isinstance(value, float) and value.is_integer():
        return f"{value:g}"
    return "(default)" if value is None else str(value)


def plant_options(p: argparse.ArgumentParser) -> None:
    """--plant and the MuJoCo plant's settings (``nhmf.plants.mujoco.MujocoSettings``)."""
    p.add_argument(
        "--plant",
        choices=["nhmf", "mujoco"],
        default="nhmf",
        help="nhmf: nhmf's constrained simulator (ideal rolling); mujoco: MuJoCo's contact "
        "physics, wheels that can slip (needs nhmf[mujoco]; default: %(default)s)",
    )
    p.add_argument(
        "--friction",
        type=float,
        default=None,
        metavar="MU",
        help="--plant mujoco: wheel-ground friction coefficient (default: 1)",
    )
    p.add_argument(
        "--mj-timestep",
        type=float,
        default=None,
        metavar="S",
        help="--plant mujoco: MuJoCo's step [s]; --dt must be a multiple (default: 0.001)",
    )
    p.add_argument(
        "--mj-solver",
        choices=["Newton", "CG", "PGS"],
        default=None,
        help="--plant mujoco: MuJoCo's constraint solver (default: Newton)",
    )
    p.add_argument(
        "--mj-integrator",
        choices=["Euler", "implicitfast", "implicit", "RK4"],
        default=None,
        help="--plant mujoco: MuJoCo's integrator (default: implicitfast)",
    )
    p.add_argument(
        "--mj-cone",
        choices=["elliptic", "pyramidal"],
        default=None,
        help="--plant mujoco: friction cone (default: elliptic)",
    )
    p.add_argument(
        "--mj-solref",
        type=float,
        nargs=2,
        default=None,
        metavar=("TIMECONST", "DAMPRATIO"),
        help="--plant mujoco: contact softness (default: 0.02 1)",
    )
    p.add_argument(
        "--wheel-contact",
        choices=["point", "urdf"],
        default=None,
        help="--plant mujoco: point: a sphere of the wheel's radius (one contact, the thin "
        "disc nhmf models); urdf: the wheel's own collision shape (default: point)",
    )
    p.add_argument(
        "--mj-arm-dynamics",
        choices=["urdf", "none"],
        default=None,
        help="--plant mujoco with --arm: urdf: the arm joints keep their URDF <dynamics> "
        "damping and friction; none: left out, as nhmf's model of the arm (default: urdf)",
    )


def mujoco_settings(args: argparse.Namespace) -> Any:
    """The MujocoSettings of --plant mujoco (validated before any work), or None for
    --plant nhmf (then no MuJoCo option may be given)."""
    from ..errors import SettingError

    given = {
        "friction": args.friction,
        "timestep": args.mj_timestep,
        "solver": args.mj_solver,
        "integrator": args.mj_integrator,
        "cone": args.mj_cone,
        "solref": tuple(args.mj_solref) if args.mj_solref else None,
        "wheel_contact": args.wheel_contact,
        "arm_dynamics": getattr(args, "mj_arm_dynamics", None),
    }
    given = {k: v for k, v in given.items() if v is not None}
    if args.plant != "mujoco":
        if given:
            from ..plants.mujoco import word

            flags = ", ".join(word(k) for k in given)
            raise SettingError(f"{flags} apply to --plant mujoco only")
        return None
    from ..plants.mujoco import MujocoSettings, _import_mujoco

    _import_mujoco()
    settings = MujocoSettings(**given)
    wrong = {
        "--integrator rk4": args.integrator != "semi-implicit",
        "--actuation generalized": args.actuation == "generalized",
        "--force-feedback sensor": args.force_feedback != "exact",
    }
    bad = [k for k, v in wrong.items() if v]
    if bad:
        raise SettingError(
            f"{', '.join(bad)} do not apply to --plant mujoco (MuJoCo integrates, the wheels "
            "are driven by torques): drop them"
        )
    steps = args.dt / settings.timestep
    if abs(steps - round(steps)) > 1e-9 * steps or round(steps) < 1:
        raise SettingError(
            f"--dt {args.dt:g} must be a whole number of --mj-timestep {settings.timestep:g}"
        )
    return settings


def loop_options(
    p: argparse.ArgumentParser, *, t_end: float | None, actuation: str | None = "generalized"
) -> None:
    p.add_argument(
        "--actuation",
        choices=["generalized", "wheels"],
        default=actuation,
        help="generalized: apply B2*tau of (15) as an n-vector (the proof's assumption); "
        "wheels: the actuators through B (default: "
        + (actuation or "generalized for built-in systems, wheels for URDF bases")
        + ")",
    )
    p.add_argument(
        "--integrator",
        choices=["semi-implicit", "rk4"],
        default="semi-implicit",
        help="time stepping (default: %(default)s)",
    )
    p.add_argument("--dt", type=float, default=1e-3, help="step [s] (default: %(default)s)")
    p.add_argument(
        "--t-end",
        type=float,
        default=t_end,
        help="horizon [s] (default: "
        + (f"{t_end:g}" if t_end is not None else "30 for built-in systems, 40 for URDF bases")
        + ")",
    )
    p.add_argument(
        "--force-feedback",
        choices=["exact", "sensor"],
        default="exact",
        help="exact: solve the lambda loop each step; sensor: first-order force sensor "
        "(default: %(default)s)",
    )
    p.add_argument(
        "--sensor-bandwidth",
        type=float,
        default=100.0,
        action=Given,
        help="with --force-feedback sensor: force-sensor bandwidth [rad/s] (default: %(default)s)",
    )
    p.add_argument(
        "--out",
        metavar="DIR",
        default=None,
        help="output folder (default: "
        + ("results/paper" if actuation else "results/run-SYSTEM, e.g. results/run-tiago")
        + "; printed at the end)",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="overwrite results already in --out (and --html); without it they are refused",
    )
    max_memory_option(p)
    p.add_argument(
        "--no-figures", action="store_true", help="write the results (.npz and .json) only"
    )
    p.add_argument(
        "--svg",
        action="store_true",
        help="write each figure as SVG too (default: PNG only)",
    )
    p.add_argument(
        "--json",
        action="store_true",
        help="put every array into the .json too, as lists (default: the arrays are in the "
        ".npz only, the .json holds meta and summary)",
    )
    p.add_argument(
        "--html",
        metavar="FILE",
        default=None,
        help="write a self-contained Meshcat animation (needs nhmf[viz])",
    )
    p.add_argument(
        "--view",
        action="store_true",
        help="play the run live in a Meshcat viewer (prints the URL; Ctrl-C stops)",
    )
    p.add_argument(
        "--fps",
        type=float,
        default=30.0,
        action=Given,
        help="with --html or --view: animation keyframes per second (default: %(default)s)",
    )
    p.add_argument(
        "--speed-factor",
        type=float,
        default=1.0,
        action=Given,
        help="with --view: live playback speed (default: %(default)s)",
    )
    p.add_argument(
        "--zmq-url",
        default=None,
        help="with --html or --view: reuse a running Meshcat server (e.g. tcp://127.0.0.1:6000) instead of starting one",
    )


def max_memory_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--max-memory",
        type=float,
        default=4.0,
        metavar="GB",
        help="refuse a run whose recorded samples are estimated above this, before it starts "
        "(default: %(default)s GB)",
    )


def wrap(text: str) -> str:
    """A description wrapped as argparse would (its epilog-preserving formatter does not)."""
    import textwrap

    return textwrap.fill(text, width=78)


def exit_on_next_signal(code: int) -> None:
    import os
    import signal

    def now(signum: int, frame: Any) -> None:
        os._exit(code)

    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, now)


# ------------------------------------------------ a loop like a robot's (issue #26)
#: nhmf.conditions.DISTURBANCE_GRAMMAR (not imported: ``--help`` stays light; a test
#: checks that the two agree)
DISTURBANCE_GRAMMAR = "const:B, sine:B@F (bound B, frequency F Hz) or random:B"

#: the options of :func:`conditions_options` -> their dests (``--seed``: the run's seed)
CONDITION_DESTS = {
    "--control-rate": "control_rate",
    "--control-delay": "control_delay",
    "--encoder-ticks": "encoder_ticks",
    "--velocity-cutoff": "velocity_cutoff",
    "--state-noise": "state_noise",
    "--force-noise": "force_noise",
    "--disturbance": "disturbance",
}


def conditions_options(p: argparse.ArgumentParser, *, seed: bool = True) -> None:
    """``--control-rate``, ``--control-delay``, ``--encoder-ticks``, ``--velocity-cutoff``,
    ``--state-noise``, ``--force-noise``, ``--disturbance`` (and ``--seed`` when ``seed``):
    :class:`nhmf.conditions.Conditions` from the command line, all off by default."""
    g = p.add_argument_group(
        "a loop like a robot's (nhmf.conditions; all off by default: the ideal loop)"
    )
    g.add_argument(
        "--control-rate",
        type=float,
        metavar="HZ",
        default=None,
        help="the controller's rate [Hz], a zero-order hold between its ticks while the plant "
        "steps at --dt; 1/(HZ dt) must be a whole number (default: every plant step)",
    )
    g.add_argument(
        "--control-delay",
        metavar="N|Xms|Xs",
        default=None,
        help="the command's delay: N controller samples, or a time (e.g. 1ms, 0.002s) that is "
        "a whole number of plant steps and may be shorter than a controller period "
        "(default: none)",
    )
    g.add_argument(
        "--encoder-ticks",
        type=int,
        metavar="N",
        default=None,
        help="encoder ticks per revolution of theta and every revolute joint (velocities: the "
        "difference of the counts over the controller period; default: exact angles)",
    )
    g.add_argument(
        "--velocity-cutoff",
        type=float,
        metavar="HZ",
        default=None,
        help="with --encoder-ticks: first-order low-pass of the velocity estimate [Hz] "
        "(default: none)",
    )
    g.add_argument(
        "--state-noise",
        type=float,
        metavar="S",
        default=0.0,
        help="std of Gaussian noise on the measured q and qdot (m, rad; m/s, rad/s; default: 0)",
    )
    g.add_argument(
        "--force-noise",
        type=float,
        metavar="S",
        default=0.0,
        help="std of Gaussian noise on the measured lambda [N] (default: 0)",
    )
    g.add_argument(
        "--disturbance",
        metavar="SPEC",
        default=None,
        help=f"a bounded generalized force on every coordinate (N, N m): {DISTURBANCE_GRAMMAR}, "
        "e.g. const:0.5, sine:0.5@2, random:0.5 (default: none)",
    )
    if seed:
        g.add_argument(
            "--seed",
            type=int,
            default=0,
            help="seed of the noise and the random disturbance (default: %(default)s)",
        )


def control_delay(text: Any) -> dict[str, Any]:
    """``--control-delay`` as Conditions keywords: ``N`` samples, or ``Xms``/``Xs``."""
    from ..errors import SettingError

    if text is None:
        return {}
    s = str(text).strip().lower()
    for suffix, scale in (("ms", 1e-3), ("s", 1.0)):
        if s.endswith(suffix):
            try:
                value = float(s[: -len(suffix)]) * scale
            except ValueError:
                break
            return {"control_delay_s": value}
    try:
        return {"control_delay": int(s)}
    except ValueError:
        raise SettingError(
            f"--control-delay {text!r} must be N controller samples (a whole number) or a "
            "time such as 1ms or 0.002s"
        ) from None


def conditions_of(args: argparse.Namespace) -> Any:
    """The :class:`nhmf.conditions.Conditions` of the options (checked, one line), or
    None when every one is off."""
    from ..conditions import Conditions

    kw: dict[str, Any] = {
        "control_rate": args.control_rate,
        "encoder_ticks": args.encoder_ticks,
        "velocity_cutoff": args.velocity_cutoff,
        "state_noise": args.state_noise,
        "force_noise": args.force_noise,
        "disturbance": args.disturbance,
        **control_delay(args.control_delay),
    }
    if getattr(args, "seed", None) is not None:
        kw["seed"] = args.seed
    if args.velocity_cutoff is not None and args.encoder_ticks is None:
        from ..errors import SettingError

        raise SettingError("--velocity-cutoff applies only with --encoder-ticks: drop it")
    cond = Conditions(**kw)
    return None if cond == Conditions(seed=cond.seed) else cond


def check_conditions(cond: Any, dt: float, t_end: float) -> None:
    """The conditions against the loop's step and horizon (one line, before any work)."""
    if cond is not None:
        cond.schedule(dt, t_end)
