"""``[controller] kind = "python"``: a user's Python controller in a scenario.

::

    [controller]
    kind = "python"
    object = "my_abs:RuleBasedABS"         # module:attribute, a class or a factory
    options = { decel = 30.0, hold = 0.02 } # its keyword arguments

runs the user's controller through everything that takes a scenario (``run_scenario``,
``simulate_batch``, ``compare``, ``study``) with the scenario's sensors, seed and timing, in
parallel: every worker imports the module itself.  The object is any callable returning a
controller (an object with ``reset(*, Ts, command_range, rng)`` and ``step(measurement)``);
if it takes a ``plant`` keyword, it gets the scenario's plant object (for model-based
controllers).  A :class:`~abslab.core.controllers.base.CompiledController` runs in the compiled
loop; any other controller is stepped from Python by the same per-sample functions.

**Code runs only when asked** (issue 33: ``object = "os:system"`` with ``options = { command
= "..." }`` ran a shell command from a data file).  A scenario, study or presets file that names
a Python object is refused, before anything is imported, unless the user allowed it: the
command line's ``--allow-python``, ``allow_python=True`` on the API's loaders and runners, the
:func:`allow_python` context manager, or the environment variable ``ABSLAB_ALLOW_PYTHON``
(``1``: every module; else a comma-separated list of trusted top-level modules, ``my_abs,lab``).
Allowed, the object must then be a controller class (a :class:`Controller` subclass, or a class
with ``reset`` and ``step`` methods) or a function marked :func:`controller_factory`; anything
else (``os:system``, ``subprocess:run``, ``builtins:__import__``) is refused before it is called.

The module is imported when the scenario is read, so a wrong path or a failing import is an
error naming ``controller.object`` at once.  It is found on ``sys.path``, else in the current
folder.  Run keys include a hash of the module's source file and of the user's modules it imports
(:attr:`~abslab.core.controllers.registry.ControllerEntry.code_fingerprint`,
:func:`user_modules`), so a resumed batch or study recomputes its rows after the controller's
code is edited.
"""

from __future__ import annotations

import contextlib
import contextvars
import hashlib
import importlib
import inspect
import math
import os
import sys
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING, Any, ClassVar, Literal, TypeVar

from pydantic import Field, field_validator

from abslab.core.controllers.base import Controller
from abslab.core.controllers.registry import ControllerEntry, register
from abslab.core.params import ParamModel
from abslab.errors import ConfigError

if TYPE_CHECKING:
    from abslab.core.plants.core import Plant

#: ``module.sub:attribute.sub`` (Python identifiers).
OBJECT_PATTERN = r"^[A-Za-z_][\w]*(\.[A-Za-z_]\w*)*:[A-Za-z_]\w*(\.[A-Za-z_]\w*)*$"

#: The environment variable that allows Python objects in data files: ``1`` (or ``all``) for
#: every module, else a comma-separated list of trusted top-level module names.
ALLOW_ENV = "ABSLAB_ALLOW_PYTHON"

#: Whether this context allows a data file to name Python code (``allow_python``).
_ALLOWED: contextvars.ContextVar[bool] = contextvars.ContextVar("abslab_allow_python",
                                                                default=False)

#: The attribute :func:`controller_factory` sets on a function.
FACTORY_MARK = "__abslab_controller_factory__"

_F = TypeVar("_F", bound=Callable[..., Any])


@contextlib.contextmanager
def allow_python(enabled: bool = True) -> Iterator[None]:
    """Within the block, scenario, study and presets data may name Python objects.

    ``allow_python(False)`` leaves the permission as it is (it never revokes one given
    outside), so entry points can pass their ``allow_python=`` argument straight through.
    """
    token = _ALLOWED.set(True) if enabled else None
    try:
        yield
    finally:
        if token is not None:
            _ALLOWED.reset(token)


def python_allowed(module: str) -> bool:
    """Whether data may name an object of ``module`` here (the context, then the environment)."""
    if _ALLOWED.get():
        return True
    env = os.environ.get(ALLOW_ENV, "").strip()
    if env.lower() in ("1", "all", "true", "yes"):
        return True
    trusted = {m.strip() for m in env.split(",") if m.strip()}
    return module.split(".")[0] in trusted


def controller_factory(fn: _F) -> _F:
    """Mark ``fn`` as a function that returns a controller, so a scenario may name it.

    A scenario's ``object`` may be a controller class or a function marked so; any other
    callable is refused before it is called (a data file must not call ``os.system``).
    """
    setattr(fn, FACTORY_MARK, True)
    return fn


def check_allowed(path: str) -> None:
    """ValueError unless the user allowed data to name Python code (nothing is imported)."""
    mod_name = path.partition(":")[0]
    if not python_allowed(mod_name):
        raise ValueError(
            f"object = {path!r}: a data file may run Python code only when you allow it: give "
            f"--allow-python (Python: allow_python=True, or abslab.allow_python()), or trust "
            f"the module with {ALLOW_ENV}={mod_name.split('.')[0]}; nothing was imported")


def check_controller_object(path: str, obj: Any) -> None:
    """ValueError unless ``obj`` is a controller class or a marked factory (nothing is called)."""
    if isinstance(obj, type):
        if issubclass(obj, Controller) or (callable(getattr(obj, "reset", None))
                                           and callable(getattr(obj, "step", None))):
            return
        raise ValueError(f"object = {path!r}: the class {obj.__qualname__} is not a controller "
                         "(no abslab.Controller subclass, no reset and step methods)")
    if getattr(obj, FACTORY_MARK, False) is True:
        return
    raise ValueError(f"object = {path!r}: a {type(obj).__name__} that is neither a controller "
                     "class nor a function marked @abslab.controller_factory; nothing was "
                     "called")


def resolve(path: str) -> Any:
    """The object ``module:attribute`` names, importing the module (ValueError if it cannot).

    It must be a controller class or a :func:`controller_factory` (:func:`check_controller_object`).

    The module is looked up on ``sys.path``; if it is not found there, the current folder is
    added to ``sys.path`` (as ``python -m`` would have it) and it is looked up once more.
    """
    mod_name, _, attr = path.partition(":")
    try:
        try:
            module = importlib.import_module(mod_name)
        except ModuleNotFoundError as exc:
            top = mod_name.split(".")[0]
            if exc.name != top or os.getcwd() in sys.path:
                raise
            sys.path.append(os.getcwd())
            module = importlib.import_module(mod_name)
    except ModuleNotFoundError as exc:
        raise ValueError(f"object = {path!r}: no module {exc.name!r} (not on sys.path nor in "
                         f"the current folder {os.getcwd()})") from None
    except Exception as exc:  # the user's module may raise anything while importing
        raise ValueError(f"object = {path!r}: importing {mod_name!r} failed: "
                         f"{type(exc).__name__}: {exc}") from None
    obj: Any = module
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ValueError(f"object = {path!r}: {mod_name!r} has no attribute {attr!r}")
        obj = getattr(obj, part)
    if not callable(obj):
        raise ValueError(f"object = {path!r}: {type(obj).__name__} is not callable; give a "
                         "controller class or a function that returns a controller")
    check_controller_object(path, obj)
    return obj


class PythonControllerConfig(ParamModel):
    """A user's Python controller: where it is and its keyword arguments."""

    error_prefix: ClassVar[str] = "controller"
    kind: Literal["python"]
    object: str = Field(pattern=OBJECT_PATTERN,
                        description="module:attribute of a controller class or factory")
    options: dict[str, Any] = Field(default_factory=dict,
                                    description="keyword arguments of the object")

    @field_validator("object")
    @classmethod
    def _importable(cls, v: str) -> str:
        check_allowed(v)  # before the import: importing a module runs its code
        resolve(v)
        return v

    @field_validator("options")
    @classmethod
    def _finite(cls, v: dict[str, Any]) -> dict[str, Any]:
        def walk(x: Any, where: str) -> None:
            if isinstance(x, float) and not math.isfinite(x):
                raise ValueError(f"options = {v!r}: {where} = {x!r}, but every number of a "
                                 "scenario must be finite")
            if isinstance(x, dict):
                for k, y in x.items():
                    walk(y, f"{where}.{k}" if where else str(k))
            elif isinstance(x, list | tuple):
                for i, y in enumerate(x):
                    walk(y, f"{where}[{i}]")

        walk(v, "")
        return v


def _build(cfg: PythonControllerConfig, plant: Plant) -> Controller:
    try:
        factory = resolve(cfg.object)
    except ValueError as exc:
        raise ConfigError(f"controller.{exc}") from None
    kwargs = dict(cfg.options)
    try:
        params = inspect.signature(factory).parameters
    except (TypeError, ValueError):  # a builtin or C callable: no signature to read
        params = {}  # type: ignore[assignment]
    if "plant" in params and "plant" not in kwargs:
        kwargs["plant"] = plant
    try:
        ctrl = factory(**kwargs)
    except TypeError as exc:
        raise ConfigError(f"controller.options = {cfg.options!r}: {cfg.object} refused them: "
                          f"{exc}") from None
    except Exception as exc:  # the user's __init__ (issue 33: its FileNotFoundError read as
        # abslab's own "no such file", naming no controller)
        raise ConfigError(f"controller.object = {cfg.object!r}: building it with options "
                          f"{cfg.options!r} raised {type(exc).__name__}: {exc}") from None
    if not (callable(getattr(ctrl, "reset", None)) and callable(getattr(ctrl, "step", None))):
        raise ConfigError(f"controller.object = {cfg.object!r}: returned a "
                          f"{type(ctrl).__name__}, which has no reset(*, Ts, command_range, "
                          "rng) and step(measurement) methods")
    return ctrl  # type: ignore[no-any-return]


def _library_dirs() -> tuple[str, ...]:
    """The folders of the standard library, of installed packages and of abslab itself."""
    import sysconfig

    paths = {sysconfig.get_paths()[k] for k in ("stdlib", "platstdlib", "purelib", "platlib")}
    paths.add(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # abslab/core
    paths.add(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
    return tuple(sorted(os.path.realpath(p) + os.sep for p in paths))


def _user_file(module: Any, libraries: tuple[str, ...]) -> str | None:
    """The module's source file if it is the user's, else None.

    Not the user's: the standard library's, an installed package's, abslab's.
    """
    try:
        src = inspect.getsourcefile(module)
    except TypeError:  # a built-in module
        return None
    if src is None or not os.path.isfile(src):
        return None
    real = os.path.realpath(src)
    return None if real.startswith(libraries) else real


def user_modules(module_name: str) -> dict[str, str]:
    """The user's modules that a controller's module runs: name -> source file.

    The module itself, every module of its top-level package that is loaded, and, followed
    from each, the packages above it and every module it imported (``import helper`` and
    ``from helper import x``, as the module's globals hold them) that is not of the standard
    library, an installed package or abslab.  A module imported only inside a function,
    after the scenario was read, is not seen (said where resume is described).
    """
    libraries = _library_dirs()
    top = module_name.split(".")[0]
    todo = [m for name, m in list(sys.modules.items())
            if m is not None and (name == top or name.startswith(top + "."))]
    found: dict[str, str] = {}
    seen: set[str] = set()
    while todo:
        mod = todo.pop()
        name = getattr(mod, "__name__", None)
        if not isinstance(name, str) or name in seen:
            continue
        seen.add(name)
        path = _user_file(mod, libraries)
        if path is None:
            continue
        found[name] = path
        parent = name.rpartition(".")[0]
        if parent and sys.modules.get(parent) is not None:  # a package's __init__ runs too
            todo.append(sys.modules[parent])
        for value in list(vars(mod).values()):
            if isinstance(value, type(sys)):
                todo.append(value)
            else:
                owner = getattr(value, "__module__", None)
                if isinstance(owner, str) and owner not in seen and owner in sys.modules:
                    todo.append(sys.modules[owner])
    return found


def module_state(path: str) -> str:
    """A digest of the module-level state of a Python controller's module (``module:attr``).

    The module's own variables (not its functions, classes and imported modules) and the
    class attributes of the classes it defines, by their ``repr``.  A run that changes it
    leaves the next run of the same worker process another start: a study's results then
    depend on which runs each worker did before, and on ``--workers`` (issue 33: unwarned).
    "" if the module is not loaded.
    """
    module = sys.modules.get(path.partition(":")[0])
    if module is None:
        return ""
    def values(namespace: dict[str, Any], prefix: str) -> None:
        for name, value in sorted(namespace.items()):
            if name.startswith("__") or callable(value) or isinstance(value, type(sys)):
                continue
            try:
                text = repr(value)
            except Exception:  # a value whose repr fails: its identity stands in
                text = f"<{type(value).__name__} {id(value)}>"
            parts.append(f"{prefix}{name}={text[:10_000]}")

    parts: list[str] = []
    values(vars(module), "")
    for name, value in sorted(vars(module).items()):
        if isinstance(value, type) and value.__module__ == module.__name__:
            values(dict(vars(value)), f"{name}.")
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()[:16]


#: The row column that says a run changed its controller module's state (:func:`module_state`).
STATE_CHANGED = "controller_module_state_changed"


def warn_state_changed(rows: Any) -> None:
    """One warning if any row says that its run changed its controller module's state."""
    import warnings

    names = sorted({str(r.get("name", "")) for r in rows if r.get(STATE_CHANGED)})
    if names:
        warnings.warn(
            f"{len(names)} run(s) changed their Python controller module's global state (the "
            f"first: {names[0]}): a worker's next run then starts from another state, so the "
            "results depend on which runs each worker did, and on the number of workers; keep "
            "the state in the controller object (set in reset)", RuntimeWarning, stacklevel=3)


#: sha256 of the user's source files by (path, inode, size, mtime): a study's run keys hash
#: each file once per version, not once per run.
_DIGESTS: dict[tuple[str, int, int, int], str] = {}


def _digest(path: str) -> str:
    st = os.stat(path)
    stamp = (path, st.st_ino, st.st_size, st.st_mtime_ns)
    if stamp not in _DIGESTS:
        if len(_DIGESTS) > 4096:
            _DIGESTS.clear()
        with open(path, "rb") as fh:
            _DIGESTS[stamp] = hashlib.sha256(fh.read()).hexdigest()
    return _DIGESTS[stamp]


def source_fingerprint(cfg: PythonControllerConfig) -> str:
    """sha256 (16 hex) of the object's module and the user's modules it imports.

    Those of :func:`user_modules`; "" if none has a source file.

    Issue 33: editing a module that the controller imports did not rerun its rows, since only
    the named module's file was hashed.
    """
    mod_name = cfg.object.partition(":")[0]
    if sys.modules.get(mod_name) is None:
        resolve(cfg.object)
    files = user_modules(mod_name)
    if not files:
        return ""
    h = hashlib.sha256()
    for name in sorted(files):
        try:
            h.update(f"{name}={_digest(files[name])};".encode())
        except OSError:
            h.update(f"{name}=unreadable;".encode())
    return h.hexdigest()[:16]


ENTRY = register(ControllerEntry("python", PythonControllerConfig, _build,
                                 code_fingerprint=source_fingerprint))
