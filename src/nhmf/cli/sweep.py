"""``nhmf sweep``: sampled plants × controllers, resumable, local or on Dask."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from ..robots import spelled
from ._common import (
    CONDITION_DESTS,
    CONTROLLERS,
    SYSTEMS,
    base_kwargs,
    base_options,
    cli_value,
    conditions_of,
    conditions_options,
    default_out,
    exit_on_next_signal,
    gain_arg,
    gains_arg,
    max_memory_option,
    offset_arg,
    refuse_settings_with_config,
    xacro_args,
)

#: the SweepSpec fields -> the ``nhmf sweep`` options' dests
SWEEP_CONFIG_DESTS = {
    "system": "system",
    "samples": "samples",
    "seed": "seed",
    "controllers": "controllers",
    "trajectory": "trajectory",
    "t_end": "t_end",
    "dt": "dt",
    "integrator": "integrator",
    "rho": "rho",
    "gamma": "gamma",
    "scale": "scale",
    "wheels": "wheels",
    "wheel_radius": "wheel_radius",
    "track_scale": "track_scale",
    "package_dirs": "package_dir",
    "roles": "role",
    "xacro_args": "xacro_arg",
    "gains": "gain",
    "offset": "offset",
    # a loop like a robot's (nhmf.conditions): the options' own dests, and --sweep
    **{dest: dest for dest in CONDITION_DESTS.values()},
    "sweep_condition": "sweep",
    "arm": "arm",
    "arm_trajectory": "arm_trajectory",
    "payload": "payload",
}


def _cmd_sweep(args: argparse.Namespace) -> int:
    from .. import config
    from ..errors import SettingError

    if args.config is not None:
        refuse_settings_with_config(args, "sweep", SWEEP_CONFIG_DESTS)
        spec = config.sweep_spec(config.read(args.config, "sweep"))
        args.system = spec.system
    elif args.system is None:
        raise SettingError("give a SYSTEM, or --config FILE to repeat a sweep")
    else:
        args.system = spelled(args.system)  # knife_edge and knife-edge: one name
        spec = _sweep_spec(args)
    return _run_sweep_command(args, spec)


def _sweep_spec(args: argparse.Namespace) -> Any:
    from .. import sweep

    return sweep.SweepSpec(
        system=args.system,
        samples=args.samples,
        seed=args.seed,
        controllers=tuple(args.controllers.split(",")),
        trajectory=args.trajectory,
        t_end=args.t_end,
        dt=args.dt,
        integrator=args.integrator,
        rho=args.rho,
        gamma=args.gamma,
        scale=None if args.scale is None else tuple(args.scale),
        wheels=args.wheels,
        wheel_radius=args.wheel_radius,
        track_scale=args.track_scale,
        package_dirs=tuple(args.package_dir or ()),
        roles=tuple(base_kwargs(args).get("roles", {}).items()),
        xacro_args=tuple(xacro_args(args).items()),
        plant=args.plant,
        friction=tuple(args.friction) if args.friction else (0.05, 1.5),
        gains=tuple((gains_arg(args) or {}).items()),
        offset=args.offset,
        arm=tuple(args.arm or ()),
        arm_trajectory=args.arm_trajectory,
        payload=args.payload,
        **_sweep_conditions(args),
    )


def _sweep_conditions(args: argparse.Namespace) -> dict[str, Any]:
    """SweepSpec's ``conditions`` (the loop options, checked) and ``sweep_condition`` /
    ``sweep_values`` of ``--sweep NAME=V1,V2,...``."""
    from ..errors import SettingError
    from ..sweep import SWEEPABLE

    cond = conditions_of(_no_seed(args))
    kw: dict[str, Any] = {}
    if cond is not None:
        keep = {f: getattr(cond, f) for f in cond.__dataclass_fields__ if f != "seed"}
        default = type(cond)()
        pairs = [(k, v) for k, v in keep.items() if v != getattr(default, k)]
        kw["conditions"] = tuple((k, v.label() if hasattr(v, "label") else v) for k, v in pairs)
    if args.sweep is None:
        return kw
    names = ", ".join(n.replace("_", "-") for n in SWEEPABLE)
    name, sep, values = args.sweep.partition("=")
    name = name.strip().replace("-", "_")
    if not sep or name not in SWEEPABLE:
        raise SettingError(
            f"--sweep {args.sweep!r} must be NAME=V1,V2,... with NAME one of {names}"
        )
    try:
        kw["sweep_values"] = tuple(float(v) for v in values.split(","))
    except ValueError:
        raise SettingError(f"--sweep {args.sweep!r}: the values must be numbers") from None
    kw["sweep_condition"] = name
    return kw


def _no_seed(args: argparse.Namespace) -> argparse.Namespace:
    """``args`` without ``seed`` (the sweep's seed is SweepSpec's own)."""
    ns = argparse.Namespace(**vars(args))
    ns.seed = None
    return ns


def _run_sweep_command(args: argparse.Namespace, spec: Any) -> int:
    from .. import _checks, config, sweep
    from ..errors import SettingError

    if spec.plant == "mujoco":
        from ..plants.mujoco import _import_mujoco

        _import_mujoco()
    elif getattr(args, "friction", None):
        raise SettingError("--friction applies to --plant mujoco only")
    if getattr(args, "svg", False) and args.no_figures:
        raise SettingError("--svg writes the figure as SVG too: drop --no-figures, or --svg")
    if args.resume is None:  # (a trajectory other than the circle: its own folder)
        traj = str(spec.trajectory)
        stem = "" if traj == "circle" else "-" + Path(traj).stem
        stem += "-arm" if spec.arm else ""  # (an arm: its own folder too)
        args.out = args.out or str(default_out("sweep", args.system + stem))
    from ..simulate import SimOptions, check_memory

    _checks.positive(args.max_memory, "--max-memory")
    check_memory(SimOptions(t_end=spec.horizon, dt=spec.dt, max_memory=args.max_memory * 1e9))
    out, finished = _sweep_folder(args, spec)
    partial = out / "sweep.partial.csv"
    where = f"Dask scheduler {args.scheduler}" if args.scheduler else "local processes"
    again = f", {len(finished)} finished runs kept" if finished else ""
    print(
        f"sweep {spec.system}: {spec.samples} parameter sets x {len(spec.controllers)} "
        f"controllers on {where}{again}",
        file=sys.stderr,
    )
    import warnings

    from ..errors import SchedulerError, SweepInterrupted

    def show(message: Any, *_: Any, **__: Any) -> None:  # at once, not after the runs
        print(f"warning: {message}", file=sys.stderr, flush=True)

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("always")
            warnings.showwarning = show
            rows = sweep.run_sweep(
                spec,
                workers=args.workers,
                oversubscribe=args.oversubscribe,
                hold_signals=getattr(args, "as_program", False),
                scheduler=args.scheduler,
                progress=sweep.progress_bar(),
                partial=partial,
                finished=finished,
                max_memory=args.max_memory * 1e9,
            )
    except SchedulerError:  # nothing ran: the folder, if new, is removed (OutputFolder)
        raise
    except SweepInterrupted as exc:  # keep what finished
        # Ctrl-C 130, SIGTERM 143; a worker lost (crashed, killed) is a failure, 1
        code = {"SIGTERM": 143, "Ctrl-C": 130}.get(exc.reason, 1)
        if getattr(args, "as_program", False) and code != 1:  # until the process ends (its
            exit_on_next_signal(code)  # own shutdown too), a second Ctrl-C exits at once
        print(
            f"\nnhmf: {exc}; the {len(exc.rows)} finished runs are in {partial}; continue "
            f"with --resume {out} (and the same settings)",
            file=sys.stderr,
        )
        return code
    formats = ("png", "svg") if args.svg else ("png",)
    written = sweep.write_outputs(spec, rows, out, figures=not args.no_figures, formats=formats)
    written.append(config.write(out, "sweep", sweep.spec_dict(spec)))
    partial.unlink(missing_ok=True)
    partial.with_suffix(sweep.SETTINGS_SUFFIX).unlink(missing_ok=True)
    args.output.commit(written)  # on disk, and in the manifest, before anything is printed
    print(sweep.format_table(sweep.summarize(rows)), end="")
    print("wrote: " + ", ".join(str(p) for p in written))
    print(f"results in {out}/")
    return 0


def _hold(args: argparse.Namespace, path: str, what: str) -> Path:
    """The sweep's folder, created and held for this command alone
    (:class:`nhmf.outputs.OutputFolder`: a second writer is refused at once)."""
    from ..outputs import OutputFolder

    args.output = args.cleanup.enter_context(OutputFolder(path, what, force=args.force))
    return args.output.path


#: what a sweep folder holds (any of them: the folder holds a sweep)
SWEEP_FILES = (
    "sweep.partial.csv",
    "sweep.partial.json",
    "sweep.csv",
    "sweep.json",
    "summary.md",
    "sweep_error.png",
    "sweep_error.svg",
    "sweep_arm_error.png",
    "sweep_arm_error.svg",
    "config.toml",
)


def _sweep_folder(args: argparse.Namespace, spec: Any) -> tuple[Path, list[dict[str, Any]]]:
    """The output folder (created and checked) and the finished rows to keep (--resume);
    a folder that already holds a sweep is refused without --resume or --force."""
    from .. import sweep
    from ..errors import ExistingResultsError, ResumeMismatchError, SettingError

    if args.resume is not None and args.force:
        raise SettingError("--resume continues a sweep and --force starts it again: give one")
    if args.resume is not None and args.out is not None and Path(args.out) != Path(args.resume):
        raise SettingError("--resume DIR writes into DIR: drop --out, or give the same folder")
    if args.resume is not None:
        if not Path(args.resume).is_dir():
            raise SettingError(f"--resume {args.resume}: no such folder")
        out = _hold(args, args.resume, "--resume")
        try:
            return out, sweep.finished_rows(spec, out)
        except ResumeMismatchError as exc:
            names = {"system": "SYSTEM", "package_dirs": "--package-dir"}
            shown = "; ".join(
                f"{names.get(k, '--' + k.replace('_', '-'))} {cli_value(a)} there, "
                f"{cli_value(b)} here"
                for k, (a, b) in exc.differences.items()
            )
            raise SettingError(
                f"--resume {out}: that sweep has other settings ({shown}); give the same "
                "settings to resume it, or use another --out"
            ) from None
    out = _hold(args, args.out, "--out")
    found = [name for name in SWEEP_FILES if (out / name).exists()]
    if found and not args.force:
        raise ExistingResultsError(
            str(out), found, f"continue it with --resume {out}, or start it again with --force"
        )
    return out, []


def add_parser(sub: Any, fmt: Any) -> None:
    """The ``sweep`` sub-command of ``sub`` (argparse sub-parsers; ``fmt``: the help formatter)."""
    sw = sub.add_parser(
        "sweep",
        help="robustness sweep: N sampled plants x every controller, in parallel",
        description="Sample N inertial parameter sets (seeded) in the system's ranges, run "
        "every controller on each, write sweep.csv (a row per run), sweep.json, summary.md "
        "(the comparison table) and sweep_error.png (--svg: SVG too).",
    )
    sw.add_argument(
        "--config",
        metavar="FILE",
        default=None,
        help="repeat the sweep a config.toml describes (every sweep writes one into --out; "
        "experiments/*.toml are the README's); no other setting may be given with it",
    )
    sw.add_argument(
        "system",
        metavar="SYSTEM",
        nargs="?",
        default=None,
        help="paper or trolley (Sec. IV: m and I_o in [0.05, 0.7]), another built-in system "
        f"({', '.join(s for s in SYSTEMS if s != 'trolley')}: the nhmf run set-up, every "
        "body scaled within --scale) or a URDF mobile base (tiago, diffdrive, a path; every "
        "body scaled within --scale)",
    )
    sw.add_argument("--samples", type=int, default=20, help="parameter sets (default: %(default)s)")
    sw.add_argument("--seed", type=int, default=0, help="random seed (default: %(default)s)")
    where = sw.add_mutually_exclusive_group()
    where.add_argument(
        "--workers",
        type=int,
        default=None,
        help="local worker processes (default: one per CPU; 1 runs in this process; more "
        "than the CPUs: capped at them, with a warning, unless --oversubscribe)",
    )
    where.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        default=None,
        help="run on a Dask distributed scheduler (e.g. tcp://10.0.0.5:8786; needs nhmf[cluster])",
    )
    sw.add_argument(
        "--oversubscribe",
        action="store_true",
        help="with --workers above the CPU count: start that many processes anyway",
    )
    sw.add_argument(
        "--controllers",
        default=",".join(CONTROLLERS),
        help="comma-separated subset of " + ", ".join(CONTROLLERS) + " (pd: kinematic-pd; "
        "--controller NAME for one; default: all)",
    )
    sw.add_argument(
        "--trajectory",
        default="circle",
        help="paper, trolley: circle or exciting (varying speed and radius); other built-in "
        "systems and URDF bases: circle, lane-change or figure-eight; any system: a CSV file t,x,y[,theta] "
        "(the horizon: its last sample) (default: "
        "%(default)s)",
    )
    sw.add_argument(
        "--t-end",
        type=float,
        default=None,
        help="horizon [s] (default: 10 for paper and trolley, 30 for the others)",
    )
    sw.add_argument("--dt", type=float, default=1e-3, help="step [s] (default: %(default)s)")
    sw.add_argument(
        "--integrator",
        choices=["semi-implicit", "rk4"],
        default="semi-implicit",
        help="time stepping (default: %(default)s)",
    )
    sw.add_argument(
        "--rho",
        type=float,
        default=None,
        help="the robust law's rho (default: 1 for paper, else the guaranteed bound over the "
        "ranges; a smaller value warns with the bound)",
    )
    sw.add_argument(
        "--gamma",
        type=float,
        default=None,
        help="adaptation gain Gamma (default: 1; with --arm 0.1, in the arm law's relative "
        "units, nhmf.scenario.ARM_GAMMA)",
    )
    sw.add_argument(
        "--plant",
        choices=["nhmf", "mujoco"],
        default="nhmf",
        help="nhmf: sampled inertial parameters on nhmf's plant; mujoco: the URDF's on "
        "MuJoCo's contact physics, --samples friction coefficients over --friction "
        "(needs nhmf[mujoco]; default: %(default)s)",
    )
    sw.add_argument(
        "--friction",
        type=float,
        nargs=2,
        metavar=("LO", "HI"),
        default=None,
        help="--plant mujoco: the friction range, spaced geometrically (default: 0.05 1.5)",
    )
    sw.add_argument(
        "--scale",
        type=float,
        nargs=2,
        metavar=("LO", "HI"),
        default=None,
        help="built-in systems (not paper, trolley) and URDF bases: per-body parameter scale "
        "range (default: 0.7 1.3)",
    )
    sw.add_argument(
        "--gain",
        action="append",
        type=gain_arg,
        metavar="NAME=V",
        default=None,
        help="change one gain of every controller, the rest keep the system's defaults (as "
        "nhmf run --gain; rho is --rho); repeatable",
    )
    sw.add_argument(
        "--offset",
        type=offset_arg,
        metavar="X,Y,THETA",
        default=None,
        help="the start off the desired path, q(0) = q_d(0) + offset [m, m, rad] (a car: "
        "X,Y,THETA,PHI; default: the system's)",
    )
    base_options(sw)
    from .run import arm_arg

    sw.add_argument(
        "--arm",
        type=arm_arg,
        default=None,
        metavar="JOINT,...|all",
        help="URDF bases: leave these joints free and move them along --arm-trajectory under "
        "the same law (as nhmf run --arm); their bodies are scaled with the base's, and the "
        "table and figure add the arm's final joint error",
    )
    sw.add_argument(
        "--arm-trajectory",
        default="hold",
        metavar="{hold,sine} or FILE",
        help="with --arm: hold, sine or a CSV t,JOINT,... (as nhmf run; default: %(default)s)",
    )
    sw.add_argument(
        "--payload",
        type=float,
        default=0.0,
        metavar="KG",
        help="with --arm: an unknown payload in the uncertainty box, a point mass drawn in "
        "[0, KG] at the centre of mass of the last arm joint's body (the hand), which the "
        "controllers' model does not have (default: none)",
    )
    sw.add_argument(
        "--out",
        metavar="DIR",
        default=None,
        help="output folder (default: results/sweep-SYSTEM, e.g. results/sweep-paper; "
        "results/sweep-SYSTEM-TRAJECTORY for a trajectory other than the circle)",
    )
    again = sw.add_mutually_exclusive_group()
    again.add_argument(
        "--resume",
        metavar="DIR",
        default=None,
        help="continue the interrupted sweep in DIR (same settings): only the missing runs "
        "run, and the outputs are an uninterrupted sweep's",
    )
    again.add_argument(
        "--force",
        action="store_true",
        help="start again in a folder that already holds a sweep (its results are replaced)",
    )
    max_memory_option(sw)
    sw.add_argument("--no-figures", action="store_true", help="write the tables only")
    conditions_options(sw, seed=False)
    sw.add_argument(
        "--sweep",
        metavar="NAME=V1,V2,...",
        default=None,
        help="sweep a loop condition on the nominal plant instead of sampling its parameters: "
        "NAME one of control-rate, control-delay (samples), encoder-ticks, state-noise, "
        "force-noise, disturbance (its bound; the kind of --disturbance, else const), e.g. "
        "control-rate=1000,500,200,100,50; the other loop options apply to every run; writes "
        "conditions.md and sweep_NAME.png",
    )
    sw.add_argument(
        "--svg", action="store_true", help="write the figure as SVG too (default: PNG only)"
    )
    sw.set_defaults(func=_cmd_sweep, subparser=sw)
