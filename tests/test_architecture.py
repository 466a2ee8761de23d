"""The package's shape: the command line is an edge nothing imports, imports form no cycle, and
the core works without the optional packages (viewer, report, progress bars)."""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import handpinch
from handpinch._optional import MissingDependency, require
from handpinch.errors import HandpinchError

PACKAGE = Path(handpinch.__file__).resolve().parent


def _module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _imports(name: str, path: Path, known: set[str]) -> set[str]:
    """handpinch modules that ``name`` imports anywhere in its body (module or function level)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base_parts = package.split(".")
                base_parts = base_parts[: len(base_parts) - (node.level - 1)]
                base = ".".join(base_parts + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            # ``from . import x`` imports the submodule x when there is one.
            targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in known else base for a in node.names]
        else:
            continue
        for target in targets:
            # The nearest enclosing module we know (``handpinch.viz.layers.X`` -> the module).
            while target and target not in known:
                target = target.rpartition(".")[0]
            if target and target != name:
                found.add(target)
    return found


def _graph() -> dict[str, set[str]]:
    modules = _modules()
    known = set(modules)
    return {name: _imports(name, path, known) for name, path in modules.items()}


def _find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle as a list of modules (first == last), or None."""
    state: dict[str, int] = {}  # 1 on the stack, 2 done
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state:
                found = visit(nxt)
                if found:
                    return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state:
            found = visit(node)
            if found:
                return found
    return None


def test_the_import_graph_is_read_correctly():
    graph = _graph()
    assert "handpinch.errors" in graph["handpinch.cli.common"]  # relative, module level
    assert "handpinch.load" in graph["handpinch.cli.common"]  # relative, inside a function
    assert "handpinch.viz" in graph["handpinch.cli.view"]
    assert "handpinch.cli.build" in graph["handpinch.cli"]  # ``from . import build``
    assert _find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _find_cycle({"a": {"b"}, "b": set()}) is None


def test_nothing_outside_the_command_line_imports_it():
    offenders = {name: sorted(t for t in targets if t == "handpinch.cli" or t.startswith("handpinch.cli."))
                 for name, targets in _graph().items()
                 if not (name == "handpinch.cli" or name.startswith("handpinch.cli."))}
    offenders = {k: v for k, v in offenders.items() if v}
    assert not offenders, f"modules importing handpinch.cli: {offenders}"


def test_the_import_graph_has_no_cycle():
    cycle = _find_cycle(_graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle or [])


_BLOCK = textwrap.dedent("""
    import importlib.abc
    import sys

    BLOCKED = {"meshcat", "matplotlib", "tqdm"}

    class Block(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name.partition(".")[0] in BLOCKED:
                raise ModuleNotFoundError(f"No module named {name!r}", name=name)
            return None

    sys.meta_path.insert(0, Block())
""")


#: The layers, bottom to top. A module may import its own layer and the layers below, never one
#: above: data flows from the model file to the report, and nothing downstream reaches back up.
#: (``docs/architecture.md`` draws the same table.)
LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("base", ("handpinch.errors", "handpinch.paper", "handpinch._optional", "handpinch._version",
              "handpinch.colours", "handpinch.detect.geometry", "handpinch.parallel", "handpinch.files")),
    ("model", ("handpinch.spec", "handpinch.hand", "handpinch.grid", "handpinch.couplings")),
    ("detectors", ("handpinch.detect",)),
    ("loading", ("handpinch.loaders", "handpinch.autodetect", "handpinch.build", "handpinch.load")),
    ("kinematics", ("handpinch._composition", "handpinch.kinematics")),
    ("evaluation", ("handpinch.settings", "handpinch.results", "handpinch.results_io",
                    "handpinch.measure", "handpinch.stream", "handpinch.paper_measure", "handpinch.evaluate")),
    ("edges", ("handpinch.report", "handpinch.viz", "handpinch.sweep")),
    ("command line", ("handpinch.cli",)),
    ("package root", ("handpinch",)),
)


def _layer(module: str) -> int:
    """Index in LAYERS of the longest prefix naming ``module``."""
    best, length = -1, -1
    for k, (_, prefixes) in enumerate(LAYERS):
        for prefix in prefixes:
            if (module == prefix or module.startswith(prefix + ".")) and len(prefix) > length:
                best, length = k, len(prefix)
    return best


def test_every_module_has_a_layer():
    assert [m for m in _graph() if _layer(m) < 0] == []


def test_no_module_imports_a_layer_above_its_own():
    up = [f"{m} ({LAYERS[_layer(m)][0]}) imports {t} ({LAYERS[_layer(t)][0]})"
          for m, targets in sorted(_graph().items()) for t in sorted(targets) if _layer(t) > _layer(m)]
    assert up == []


def test_the_detectors_work_on_arrays_alone():
    """detect/ sees no Hand, model, grid or file: it takes and returns numpy arrays."""
    allowed = {"handpinch.errors", "handpinch.paper"}
    reach = {t for m, targets in _graph().items() if m.startswith("handpinch.detect") for t in targets
             if not t.startswith("handpinch.detect")}
    assert reach <= allowed, reach - allowed


def _run_without_optional(code: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(PACKAGE.parent),
                                                                      os.environ.get("PYTHONPATH")]))}
    return subprocess.run([sys.executable, "-c", _BLOCK + textwrap.dedent(code)], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=300)


def test_the_core_works_without_the_optional_packages(tmp_path):
    run = _run_without_optional("""
        import sys
        import handpinch
        from handpinch.evaluate import evaluate

        hand = handpinch.load_hand("case1")
        ev = evaluate(hand, step_deg=45)
        print(sorted(ev.pinches), ev.pinches["alignment"].digits["thumb"].evaluated)
        try:
            import matplotlib
        except ModuleNotFoundError:
            print("blocked")
        assert not {"meshcat", "matplotlib", "tqdm"} & set(sys.modules)
    """, tmp_path)
    assert run.returncode == 0, run.stderr
    assert "['alignment', 'lateral', 'no_thumb', 'tip']" in run.stdout and "blocked" in run.stdout


def test_the_viewer_without_meshcat_says_which_extra_to_install(tmp_path):
    run = _run_without_optional("""
        import sys
        from handpinch.cli import main

        sys.exit(main(["view", "case1", "--static", "x.html"]))
    """, tmp_path)
    assert run.returncode == 2, run.stderr
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "pip install handpinch[viz]" in lines[0] and "meshcat" in lines[0], lines
    assert not (tmp_path / "x.html").exists()


def test_require_returns_the_module_or_names_the_extra():
    assert require("json", "viz") is json
    with pytest.raises(MissingDependency) as exc:
        require("handpinch_no_such_package.sub", "mjcf")
    err = exc.value
    assert isinstance(err, HandpinchError) and isinstance(err, ImportError)
    assert (err.module, err.extra) == ("handpinch_no_such_package", "mjcf")
    assert str(err) == "MJCF compilation needs handpinch_no_such_package: pip install handpinch[mjcf]"
