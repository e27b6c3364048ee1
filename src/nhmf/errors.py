"""One exception hierarchy for everything :mod:`nhmf` raises on bad input.

Every error is an :class:`NhmfError`; most also derive from the built-in exception a
caller would naturally catch (``ValueError``, ``TypeError``, ``FileNotFoundError``), so
``except ValueError`` keeps working.  Errors carry the offending data as attributes.
"""

from __future__ import annotations

import contextvars
from collections.abc import Callable
from typing import Any

#: Where messages are read: ``"python"`` (keyword arguments) or ``"cli"`` (options);
#: :func:`nhmf.cli.main` sets ``"cli"`` so that every hint uses command-line words.
SURFACE: contextvars.ContextVar[str] = contextvars.ContextVar("nhmf_surface", default="python")
#: The settings the running command offers (its argparse dests), or None (Python: every
#: keyword): hints name only what the reader can set (``nhmf paper`` has no ``--speed``).
OFFERED: contextvars.ContextVar[frozenset[str] | None] = contextvars.ContextVar(
    "nhmf_offered", default=None
)
#: where one-line notices of slow first-use work go (deriving, compiling): the command line
#: sets a printer to stderr; from Python (None) they are silent
PROGRESS: contextvars.ContextVar[Callable[[str], None] | None] = contextvars.ContextVar(
    "nhmf_progress", default=None
)


def progress(message: str) -> None:
    """Tell the user about slow first-use work (see :data:`PROGRESS`)."""
    show = PROGRESS.get()
    if show is not None:
        show(message)


#: The same setting in both vocabularies: option name -> (command line, Python).
_OPTIONS = {
    "wheels": ("--wheels LEFT,RIGHT", "wheels=(left, right)"),
    "wheel_radius": ("--wheel-radius R", "wheel_radius=R"),
    "lock": ("--lock NAME=VALUE", "lock={name: value}"),
    "keep": ("--keep NAME", "keep=[name, ...]"),
    "base_only": ("--base-only", "base_only=True"),
    "package_dirs": ("--package-dir DIR", "package_dirs=[DIR, ...]"),
    "track_scale": ("--track-scale S", "track_scale=S"),
    "wheel_model": ("--wheel-model", "wheel_model="),
    "trajectory": ("--trajectory", "trajectory="),
    "oversubscribe": ("--oversubscribe", "oversubscribe=True"),
    "role": ("--role JOINT=ROLE", "roles={joint: role}"),
    "xacro_arg": ("--xacro-arg NAME:=VALUE", "xacro_args={name: value}"),
    "dt": ("--dt", "dt"),
    "speed": ("--speed", "speed"),
    "gain": ("--gain NAME=V", "gains={name: value}"),
    "arm": ("--arm JOINT,...", "arm=[joint, ...]"),
    "arm_trajectory": ("--arm-trajectory", "arm_trajectory="),
}


def rounded(value: Any, digits: int = 4) -> str:
    """``value`` (a number, or nested lists/tuples of them) as text with ``digits``
    significant digits: what messages show of a state (never 17-digit floats)."""
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(rounded(v, digits) for v in value) + "]"
    try:
        return f"{float(value):.{digits}g}"
    except (TypeError, ValueError):
        return str(value)


def option(name: str) -> str:
    """How a message names setting ``name`` where it will be read (see :data:`SURFACE`)."""
    cli, python = _OPTIONS[name]
    return cli if SURFACE.get() == "cli" else python


def setting(name: str) -> str:
    """The bare name of setting ``name`` where it will be read (``--track-scale`` on the
    command line, ``track_scale`` in Python): for messages about its value."""
    cli, python = _OPTIONS[name]
    return cli.split()[0] if SURFACE.get() == "cli" else python.split("=")[0]


def offered(name: str) -> bool:
    """Whether the reader can set ``name`` where the message is read (see :data:`OFFERED`)."""
    names = OFFERED.get()
    return names is None or SURFACE.get() != "cli" or name in names


def try_instead(*remedies: tuple[str | None, str]) -> str:
    """``"try a, b or c"`` from ``(setting name or None, text)`` pairs, leaving out the
    remedies whose setting the reader cannot set; ``{}`` in a text is the setting's name."""
    parts = [
        text.replace("{}", setting(name)) if name else text
        for name, text in remedies
        if name is None or offered(name)
    ]
    if len(parts) > 1:
        return "try " + ", ".join(parts[:-1]) + " or " + parts[-1]
    return "try " + "".join(parts)


class NhmfError(Exception):
    """Base class of every exception raised by nhmf."""


class RobotFileNotFoundError(NhmfError, FileNotFoundError):
    """A URDF path (or robot name) that does not exist."""

    def __init__(self, path: str, hint: str = "") -> None:
        self.path = path
        msg = f"robot description not found: {path!r}"
        super().__init__(msg + (f" ({hint})" if hint else ""))


class UrdfError(NhmfError, ValueError):
    """A URDF file that cannot be turned into a model."""

    def __init__(self, path: str, problem: str) -> None:
        self.path = path
        self.problem = problem
        super().__init__(f"{path}: {problem}")


class UrdfParseError(UrdfError):
    """Malformed XML."""


class UrdfStructureError(UrdfError):
    """Well-formed XML that is not a valid kinematic tree (no links, several roots, ...)."""


class NonPhysicalInertiaError(UrdfError):
    """A link whose mass or rotational inertia is not physical."""

    def __init__(self, path: str, link: str, problem: str) -> None:
        self.link = link
        super().__init__(path, f"link {link!r}: {problem}")


class PackageUriError(UrdfError):
    """A ``package://`` URI that cannot be resolved with the given package directories."""


class ResourceOutsideError(PackageUriError):
    """A mesh or texture path that leaves the robot's folders (refused, never read)."""


class XacroError(UrdfError):
    """A xacro file, or leftover ``$(...)``/``${...}`` substitutions, in a URDF."""


class UnsupportedBaseError(UrdfError):
    """A mobile base of a kind the method does not apply to (omnidirectional, legged, ...)."""

    def __init__(self, path: str, kind: str, problem: str) -> None:
        self.kind = kind
        super().__init__(path, f"{kind} base: {problem}")


class JointError(NhmfError, ValueError):
    """A joint name or joint type that cannot be used as asked."""


class UnknownJointError(JointError):
    """A joint name that the model does not have."""

    def __init__(self, name: str, valid: list[str]) -> None:
        self.name = name
        self.valid = list(valid)
        shown = ", ".join(valid[:12]) + (", ..." if len(valid) > 12 else "")
        super().__init__(f"unknown joint {name!r}; valid joints: {shown}")


class UnsupportedJointError(JointError):
    """A joint type the planar-base model cannot expose as a world coordinate."""


class ShapeError(NhmfError, ValueError):
    """An array of the wrong shape."""

    def __init__(self, name: str, expected: tuple[int, ...], got: tuple[int, ...]) -> None:
        self.name = name
        self.expected = expected
        self.got = got
        super().__init__(f"{name} must have shape {expected}, got {got}")


class NonFiniteError(NhmfError, ValueError):
    """An array containing NaN or infinity."""

    def __init__(self, name: str, value: Any) -> None:
        self.name = name
        self.value = value
        super().__init__(f"{name} must be finite, got {value!r}")


class SettingError(NhmfError, ValueError):
    """A gain, option or setting outside its valid range."""


class TrajectoryError(NhmfError, ValueError):
    """A desired trajectory that violates the constraints or lacks what the law needs."""


class ChartError(NhmfError, ValueError):
    """A state outside the chart on which the chained-form map is a diffeomorphism."""


class SimulationDivergedError(NhmfError, ArithmeticError):
    """The closed loop produced a non-finite state; carries the last finite one."""

    def __init__(self, t: float, last_state: dict[str, Any], what: str) -> None:
        self.t = t
        self.last_state = last_state
        shown = ", ".join(f"{k}={rounded(v)}" for k, v in last_state.items())
        super().__init__(
            f"simulation diverged at t = {t:.4g} s ({what}); last finite state: {shown}; "
            + try_instead(
                ("dt", "a smaller {}"),
                ("speed", "a slower {}"),
                ("gain", f"gentler gains ({option('gain')})"),
                ("trajectory", "another trajectory"),
            )
        )


class MemoryBudgetError(SettingError):
    """A run whose recorded samples would exceed the memory budget (estimated up front)."""

    def __init__(self, steps: int, estimate: float, budget: float) -> None:
        self.steps = steps
        self.estimate = estimate
        self.budget = budget
        super().__init__(
            f"{steps} steps would record about {estimate / 1e9:.3g} GB of samples, more than "
            f"the memory budget of {budget / 1e9:.3g} GB (shorten t_end, lengthen dt, or raise "
            "max_memory)"
        )


class OutputError(NhmfError, OSError):
    """An output path that cannot be created or written (checked before simulating)."""

    def __init__(self, path: str, problem: str) -> None:
        self.path = path
        self.problem = problem
        super().__init__(f"cannot write {path!r}: {problem}")


class ExistingResultsError(OutputError):
    """An output folder that already holds results (nothing is overwritten silently)."""

    def __init__(self, path: str, found: list[str], hint: str) -> None:
        self.found = list(found)
        shown = ", ".join(found[:4]) + (", ..." if len(found) > 4 else "")
        super().__init__(path, f"it already holds results ({shown}); {hint}")


class ResultsFileError(NhmfError, ValueError):
    """A results file (``.npz``/``.json`` of :meth:`nhmf.results.Results.write`) that is
    missing or is not what nhmf writes."""

    def __init__(self, path: str, problem: str) -> None:
        self.path = path
        self.problem = problem
        super().__init__(f"cannot read results {path!r}: {problem}")


class MissingExtraError(NhmfError, ImportError):
    """An optional dependency is not installed."""

    def __init__(self, package: str, extra: str) -> None:
        self.package = package
        self.extra = extra
        super().__init__(
            f"{package} is not installed; install it with: pip install 'nhmf[{extra}]'"
        )


class TranslationError(NhmfError, ValueError):
    """Generated functions that do not fit the buffers :mod:`nhmf.native` wraps them in."""


class NhmfWarning(UserWarning):
    """Base class of warnings issued by nhmf."""


class AssumptionWarning(NhmfWarning):
    """A paper assumption (e.g. A1, lim inf |u_d1| > 0) fails on the horizon."""


class UrdfWarning(NhmfWarning):
    """Something in a URDF that nhmf reads differently from its text (e.g. wheel limits)."""


class ForceNotControllableWarning(NhmfWarning):
    """The actuators cannot reach (some) constraint directions: λ cannot track λ_d."""


class PerformanceWarning(NhmfWarning):
    """A fast path is unavailable (e.g. no C compiler for :mod:`nhmf.native`); results are
    the same, only slower."""


class CacheWarning(NhmfWarning):
    """The compiled-code cache is bypassed (a folder or file another user could write)."""


class RhoBoundWarning(NhmfWarning):
    """A given ρ does not bound ‖β − β₀‖ over the parameter ranges; carries both values."""

    def __init__(self, rho: float, bound: float) -> None:
        self.rho = rho
        self.bound = bound
        super().__init__(
            f"rho = {rho:g} does not bound the parameter ranges: the guaranteed bound is "
            f"{bound:g} (the robust law's proof needs rho >= {bound:g})"
        )


class SchedulerError(NhmfError, ConnectionError):
    """A Dask scheduler could not be reached (nothing was run or written)."""

    def __init__(self, address: str, reason: str) -> None:
        self.address = address
        super().__init__(
            f"cannot reach the Dask scheduler at {address!r}: {reason}. Start one with "
            "`dask scheduler` (and `dask worker ADDRESS`), or drop --scheduler to use local "
            "processes"
        )


class ResumeMismatchError(SettingError):
    """A sweep resumed with other settings than the folder's; ``differences`` maps each
    setting to (the folder's value, the given one)."""

    def __init__(self, folder: str, differences: dict[str, tuple[Any, Any]]) -> None:
        self.folder = folder
        self.differences = dict(differences)
        shown = ", ".join(f"{k} = {a!r} there, {b!r} here" for k, (a, b) in differences.items())
        super().__init__(f"the sweep in {folder} has other settings: {shown}")


class SweepInterrupted(NhmfError):
    """A sweep stopped early (Ctrl-C, a worker lost); ``rows`` holds the finished runs."""

    def __init__(self, rows: list[dict[str, Any]], total: int, reason: str) -> None:
        self.rows = rows
        self.total = total
        self.reason = reason
        super().__init__(f"sweep stopped after {len(rows)} of {total} runs: {reason}")
