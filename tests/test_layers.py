"""The package's shape (issue 16): one-way layers, private names kept private, long
modules explained, and an import that is cheap and has no side effect.

- Import graph: every module of orchestrator/ is read with ``ast`` and every import in
  it counts, also one inside a function: ``import a.b``, ``from a import b`` (the
  submodule a.b where there is one, else a), relative imports resolved against the
  module's package. A package's ``__init__`` counts for what it imports itself, not as
  imported along with each of its submodules. The graph must have no cycle.
- Layers: ``LAYERS`` lists the packages from the bottom up. A module may import its own
  package and the layers below its own; never a layer above, nor a sibling on its own.
- Private names: a name with a leading underscore that is not a dunder (``_x``, not
  ``__x__``) belongs to the module that defines it. ``from m import _x`` and ``m._x``
  (m any imported name, of orchestrator or not) fail, in orchestrator/ and in tests/;
  a file's own ``_x`` are its own to use.
- Long modules: a module of more than ``MAX_LINES`` lines says why in its docstring, in
  a line that begins "Long because" (e.g. "Long because the schema and its parser
  change together: ...").
- Cheap import: ``import orchestrator`` and ``python -m orchestrator --help`` import
  none of ``HEAVY``. The modules are read from ``-X importtime``, which lists every one
  imported, so the test is deterministic where a time limit would not be on a busy
  machine; tests/benchmarks/bench_imports.py measures the times (``make bench``).
- No backend change: importing every module never calls ``matplotlib.use`` nor changes
  the backend a user chose.
"""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "orchestrator"

#: The packages (and top-level modules) of orchestrator/, from the bottom layer up.
LAYERS = (
    ("__init__", "errors"),  # the package itself and its errors, which every layer may use
    ("files", "figures", "data"),  # helpers every layer may use (a refused write is an errors.EnvironmentFault)
    ("fmi",),
    ("analysis",),
    ("control",),
    ("report",),
    ("study",),
    ("identify", "ssp"),
    ("progress",),  # the command line's progress bars
    ("cli",),
    ("__main__",),
)
MAX_LINES = 500
#: What `import orchestrator` and `--help` must not load.
HEAVY = ("scipy", "pandas", "matplotlib", "dask", "fmpy", "lxml")


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(path): path for path in sorted(PACKAGE.rglob("*.py"))}


def resolved(module: str, node: ast.ImportFrom) -> str:
    """The absolute name of what `from ... import` names in `module`."""
    if not node.level:
        return node.module
    package = module if MODULES[module].name == "__init__.py" else module.rpartition(".")[0]
    for _ in range(node.level - 1):
        package = package.rpartition(".")[0]
    return f"{package}.{node.module}" if node.module else package


def imports(module: str) -> set[str]:
    """The orchestrator modules `module` imports, wherever in it."""
    found = set()
    for node in ast.walk(ast.parse(MODULES[module].read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = resolved(module, node)
            found.update(f"{base}.{a.name}" if f"{base}.{a.name}" in MODULES else base for a in node.names)
    return {name for name in found if name in MODULES and name != module}


GRAPH = {module: imports(module) for module in MODULES}


def strongly_connected(graph: dict[str, set[str]]) -> list[set[str]]:
    """The groups of two or more modules that each reach all the others (Tarjan)."""
    index, low, stack, groups = {}, {}, [], []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = set()
            while not group or w != v:
                w = stack.pop()
                group.add(w)
            if len(group) > 1:
                groups.append(group)

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return groups


def shortest_cycle(graph: dict[str, set[str]], group: set[str]) -> list[str]:
    """A shortest cycle through the group's first module, first module repeated at the end."""
    start = min(group)
    previous, queue = {start: None}, [start]
    for v in queue:
        for w in sorted(graph[v] & group):
            if w == start:
                path = [v]
                while path[-1] != start:
                    path.append(previous[path[-1]])
                return path[::-1] + [start]
            if w not in previous:
                previous[w] = v
                queue.append(w)
    raise AssertionError(f"{group} is not strongly connected")


def test_no_import_cycle():
    cycles = [f"{' -> '.join(shortest_cycle(GRAPH, group))}  (one cycle of {len(group)} modules that import "
              f"each other: {', '.join(sorted(group))})" for group in strongly_connected(GRAPH)]
    assert not cycles, "import cycles:\n" + "\n".join(cycles)


def layer(module: str) -> tuple[int, str]:
    """(its layer's place from the bottom, its package or top-level module)."""
    part = module.split(".")[1] if "." in module else "__init__"
    for place, names in enumerate(LAYERS):
        if part in names:
            return place, part
    raise AssertionError(f"{module}: {part} is in no layer of LAYERS; add it where it belongs")


def test_imports_point_down_the_layers():
    wrong = []
    for module, imported in sorted(GRAPH.items()):
        place, package = layer(module)
        for target in sorted(imported):
            target_place, target_package = layer(target)
            if target_package != package and target_place >= place:
                how = "a layer above" if target_place > place else "a sibling on its own layer"
                wrong.append(f"{module} imports {target} ({how}: {package} -> {target_package})")
    assert not wrong, "imports against the layers " + " < ".join(", ".join(n) for n in LAYERS) + ":\n" \
        + "\n".join(wrong)


def is_private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


#: names that begin with '_' and are public all the same (documented in the standard library)
PUBLIC = {"os._exit"}  # how a forked child ends without running its parent's cleanup


def private_uses(path: Path) -> list[str]:
    """Every `from m import _x`, `import m._x` and `m._x` in a file, m an imported name."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    where = path.relative_to(ROOT)
    found, imported = [], set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            found += [f"{where}:{node.lineno}: from {'.' * node.level}{node.module or ''} import {a.name}"
                      for a in node.names if is_private(a.name)]
            imported.update(a.asname or a.name for a in node.names)
        elif isinstance(node, ast.Import):
            found += [f"{where}:{node.lineno}: import {a.name}" for a in node.names
                      if any(map(is_private, a.name.split(".")))]
            imported.update(a.asname or a.name.partition(".")[0] for a in node.names)
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and is_private(node.attr):
            owner = node.value
            while isinstance(owner, ast.Attribute):
                owner = owner.value
            if isinstance(owner, ast.Name) and owner.id in imported and ast.unparse(node) not in PUBLIC:
                found.append(f"{where}:{node.lineno}: {ast.unparse(node)}")
    return found


def test_no_private_name_of_another_module():
    files = sorted(PACKAGE.rglob("*.py")) + sorted((ROOT / "tests").rglob("*.py"))
    found = [use for path in files for use in private_uses(path)]
    assert not found, "private names used outside their module:\n" + "\n".join(found)


def test_long_modules_say_why():
    unexplained = []
    for module, path in MODULES.items():
        text = path.read_text(encoding="utf-8")
        lines = len(text.splitlines())
        docstring = ast.get_docstring(ast.parse(text)) or ""
        if lines > MAX_LINES and not any(line.startswith("Long because") for line in docstring.splitlines()):
            unexplained.append(f"{module}: {lines} lines")
    assert not unexplained, (f"modules over {MAX_LINES} lines whose docstring has no line beginning "
                             "'Long because':\n" + "\n".join(unexplained))


def python(*args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    """This interpreter on this tree's package, in a child process."""
    path = os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))
    run = subprocess.run([sys.executable, *args], cwd=ROOT, capture_output=True, text=True,
                         env={**os.environ, "PYTHONPATH": path, **(env or {})}, timeout=300)
    assert run.returncode == 0, run.stderr[-3000:]
    return run


def imported_modules(*args: str) -> set[str]:
    """Every module a run imports, from its -X importtime lines ('import time: self | cumulative | name')."""
    lines = python("-X", "importtime", *args).stderr.splitlines()
    return {line.rsplit("|", 1)[1].strip() for line in lines if line.startswith("import time:")}


def test_import_orchestrator_is_cheap():
    heavy = sorted(m for m in imported_modules("-c", "import orchestrator") if m.partition(".")[0] in HEAVY)
    assert not heavy, f"`import orchestrator` imports {', '.join(heavy)}"


def test_help_is_cheap():
    heavy = sorted(m for m in imported_modules("-m", "orchestrator", "--help") if m.partition(".")[0] in HEAVY)
    assert not heavy, f"`python -m orchestrator --help` imports {', '.join(heavy)}"


IMPORT_ALL = """
import importlib, inspect, json, sys
import matplotlib
calls, use = [], matplotlib.use

def recording_use(*args, **kwargs):
    caller = inspect.currentframe().f_back.f_globals["__name__"]
    calls.append(f"{caller}: matplotlib.use{args}")
    return use(*args, **kwargs)

matplotlib.use = recording_use
for name in sys.argv[1:]:
    importlib.import_module(name)
print(json.dumps({"backend": matplotlib.get_backend(), "calls": calls}))
"""


def test_importing_never_changes_the_matplotlib_backend():
    modules = [m for m in MODULES if m != "orchestrator.__main__"]  # that one runs the command line
    seen = json.loads(python("-c", IMPORT_ALL, *modules, env={"MPLBACKEND": "svg"}).stdout)
    assert seen == {"backend": "svg", "calls": []}, seen
