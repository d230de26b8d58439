"""The package's shape: imports only downwards, one definition per parameter, names not codes."""

import ast
import re
from pathlib import Path

import pytest

import abslab

SRC = Path(abslab.__file__).resolve().parent


def _module_name(path: Path) -> str:
    rel = path.relative_to(SRC.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _resolve(name: str, modules: set[str]) -> str | None:
    """The abslab module an import names.

    A name imported from a package counts as the package unless it is a submodule.
    """
    while name and name not in modules:
        name = name.rpartition(".")[0]
    return name or None


def import_graph() -> dict[str, set[str]]:
    """Module -> the abslab modules it imports, anywhere in its source (deferred ones too)."""
    files = {_module_name(p): p for p in SRC.rglob("*.py")}
    modules = set(files)
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for mod, path in files.items():
        for node in ast.walk(ast.parse(path.read_text())):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                targets = [f"{node.module}.{a.name}" for a in node.names]
            for t in targets:
                if t.startswith("abslab"):
                    dep = _resolve(t, modules)
                    if dep and dep != mod:
                        graph[mod].add(dep)
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_cycle_finder_finds_a_cycle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycles():
    graph = import_graph()
    assert graph.get("abslab.workflows.config")  # the walk sees the imports
    assert cycles(graph) == []


# The compiled core (abslab.core) sits below every workflow, interop and reporting module, the
# CLI and the package root.  The one module outside it that it may use is the FLL/FIS reader
# (the neuro-fuzzy controller's network.initial), which imports only core.fuzzy and errors.
CORE = "abslab.core"
ABOVE = ("abslab.workflows", "abslab.interop", "abslab.reporting", "abslab.cli")
CORE_MAY_USE = {"abslab.interop.fuzzy_files"}


def test_the_core_imports_nothing_above_it():
    graph = import_graph()
    assert graph["abslab.core.loop"] and graph["abslab.workflows.config"]
    for mod, deps in graph.items():
        if not mod.startswith(CORE):
            continue
        bad = sorted(d for d in deps - CORE_MAY_USE if d == "abslab" or d.startswith(ABOVE))
        assert not bad, f"{mod} imports {bad}"
    # and the exception stays one: the reader's own imports are all in the core, or errors
    assert graph["abslab.interop.fuzzy_files"] <= {"abslab.core.fuzzy", "abslab.core.params",
                                                   "abslab.errors"}


def test_the_tree_shows_the_architecture():
    # every module but the root's few lives in one of the four subpackages
    root = {m for m in import_graph() if m.count(".") == 1}
    assert root == {"abslab._version", "abslab.errors", "abslab.cli", "abslab.core",
                    "abslab.workflows", "abslab.interop", "abslab.reporting",
                    "abslab.__main__", "abslab._interrupts"}
    # the console script's entry and what it imports before the command line: stdlib only
    graph = import_graph()
    assert graph["abslab.__main__"] == {"abslab._interrupts", "abslab.cli"}
    assert graph["abslab._interrupts"] == set()
    # the function abslab.simulate is no longer hiding a module of the same name
    assert callable(abslab.simulate) and not hasattr(abslab.simulate, "__path__")
    import importlib.util
    assert importlib.util.find_spec("abslab.simulate") is None
    assert importlib.util.find_spec("abslab.core.loop") is not None


def test_one_definition_per_parameter():
    from abslab.core.controllers.scheme import NetworkConfig
    from abslab.core.learning import LearningLaw
    from abslab.workflows.config import Scenario

    # the scenario's learning law is the runtime law: one default, one range
    assert NetworkConfig.model_fields["learning"].default_factory is LearningLaw
    assert LearningLaw().alpha == NetworkConfig().learning.alpha == 10.0
    assert Scenario.model_fields["sensors"].annotation.__name__ == "SensorModel"
    # runtime constructors validate through the same models, with the same messages
    from abslab import Hydraulic, LearningLaw, Relay
    from abslab.errors import ConfigError

    with pytest.raises(ConfigError, match=r"^controller.switch_slip = 1.5: .*less than 1"):
        Relay(1.5)
    with pytest.raises(ConfigError, match=r"^learning.alpha = 0.0: .*greater than 0"):
        LearningLaw(alpha=0.0)
    with pytest.raises(ConfigError, match=r"^actuator.time_constant = inf"):
        Hydraulic(time_constant=float("inf"))


def test_no_bare_kind_codes_in_compiled_code():
    # kinds are compared through the IntEnums of abslab.core.kinds, never as bare integers
    pat = re.compile(r"\b(kind|variant|status)\s*[=!]=\s*\d")
    offenders = [f"{p.name}:{i + 1}" for p in SRC.rglob("*.py")
                 for i, line in enumerate(p.read_text().splitlines()) if pat.search(line)]
    assert offenders == []


def test_the_theta_layout_is_written_once():
    # offsets such as 2 * I + J are computed by abslab.core.fuzzy.ThetaOffsets only; every kernel,
    # plot, the theorem check and the C generator index through it
    pat = re.compile(r"\b2 \* (I|i|i_n|layout\.I|lay\.I)\b")
    offenders = [f"{p.relative_to(SRC)}:{i + 1}" for p in SRC.rglob("*.py")
                 for i, line in enumerate(p.read_text().splitlines())
                 if pat.search(line) and "ThetaOffsets(0, I, 2 * I" not in line]
    assert offenders == []


DOC = SRC.parents[1] / "docs" / "architecture.md"


def layer_table() -> tuple[dict[str, int], dict[int, set[int]]]:
    """Module -> layer, and layer -> the layers it may import, from docs/architecture.md."""
    layers: dict[str, int] = {}
    allowed: dict[int, set[int]] = {}
    for line in DOC.read_text().splitlines():
        m = re.match(r"^\| (\d+) \| (.*) \| (.*) \|$", line)
        if not m:
            continue
        n = int(m.group(1))
        for name in re.findall(r"`([\w/]+)`", m.group(2)):
            mod = name.rstrip("/").removesuffix("__init__").rstrip("/").replace("/", ".")
            layers[f"abslab.{mod}" if mod else "abslab"] = n
        lo, _, hi = re.search(r"layers? ([\d-]+)", m.group(3)).group(1).partition("-")
        allowed[n] = set(range(int(lo), int(hi or lo) + 1))
    return layers, allowed


def _layer_of(mod: str, layers: dict[str, int]) -> int | None:
    while mod and mod not in layers:
        mod = mod.rpartition(".")[0]
    return layers.get(mod) if mod else None


def test_every_module_is_in_the_layer_table_and_imports_only_what_it_may():
    layers, allowed = layer_table()
    graph = import_graph()
    unplaced = sorted(m for m in graph if _layer_of(m, layers) is None)
    assert unplaced == [], f"modules missing from the table of docs/architecture.md: {unplaced}"
    bad = []
    for mod, deps in graph.items():
        n = _layer_of(mod, layers)
        for dep in deps:
            d = _layer_of(dep, layers)
            if d not in allowed[n]:
                bad.append(f"{mod} (layer {n}) imports {dep} (layer {d})")
    assert bad == []


MAX_ARGS = 8


def test_no_compiled_function_takes_more_than_eight_arguments():
    # plant, road, timing and sensors travel as one World struct (abslab.core.loop.World)
    import importlib
    import inspect

    from numba.core.registry import CPUDispatcher

    too_many, seen = [], set()
    for path in SRC.rglob("*.py"):
        name = _module_name(path)
        mod = importlib.import_module(name)
        for attr, obj in vars(mod).items():
            if isinstance(obj, CPUDispatcher) and obj.py_func.__module__ == name:
                seen.add(f"{name}.{attr}")
                n = len(inspect.signature(obj.py_func).parameters)
                if n > MAX_ARGS:
                    too_many.append(f"{name}.{attr}: {n}")
    assert too_many == []
    # the check sees the compiled functions: the loop and the per-sample kernels are there
    assert {"abslab.core.loop.run_loop", "abslab.core.loop.finish_sample",
            "abslab.core.loop.begin_sample", "abslab.core.loop.advance_sample",
            "abslab.core.stepping.finish_and_begin",
            "abslab.core.plants.core.plant_advance"} <= seen
