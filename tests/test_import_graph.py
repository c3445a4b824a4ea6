"""The house's import graph, read from the source (issue "house, second pass", item 1): every import of our own
modules, those inside functions included, and the package ``__init__`` modules that a dotted import runs. The
graph has no circle; the root package ``famula_lib`` (whose ``__init__`` registers the environment by a string entry
point) imports none of our modules; the learner reaches neither the world nor anything above it; the world reaches
nothing above it; the experiments never reach ``artifact/`` (the notebook runner).

Every import of a submodule runs the root package's ``__init__``, so every module reaches ``famula_lib``. That is
harmless exactly while the root imports none of ours (it is then a leaf, as ``famula_lib.checks`` is); a root that
imports one of our modules is a way up, and :func:`upward` counts it, and all it reaches, as above every layer."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PKG = "famula_lib"


def module_name(path: Path, root: Path = ROOT) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _resolve(name: str, modules: set[str]) -> str | None:
    """The module a dotted name imports (``a.b.c`` may be the module ``a.b.c`` or a name in ``a.b``)."""
    while name and name not in modules:
        name = name.rpartition(".")[0]
    return name or None


def import_graph(root: Path = ROOT, package: str = PKG) -> dict[str, set[str]]:
    """Module -> the modules of ``package`` it imports (anywhere in its body), each with the package ``__init__``
    modules that the import runs on the way (``import a.b.c`` runs ``a``, ``a.b`` and ``a.b.c``)."""
    files = {module_name(p, root): p for p in (root / package).rglob("*.py")}
    modules = set(files)
    graph: dict[str, set[str]] = {}
    for mod, path in files.items():
        targets: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text())):
            names: list[str] = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:  # relative import
                    anchor = mod.split(".") if path.name == "__init__.py" else mod.split(".")[:-1]
                    anchor = anchor[: len(anchor) - node.level + 1]
                    base = ".".join([*anchor, base] if base else anchor)
                names = [f"{base}.{a.name}" for a in node.names] + [base]
            for name in names:
                if not name.startswith(package):
                    continue
                target = _resolve(name, modules)
                if target is None:
                    continue
                parts = target.split(".")
                targets |= {".".join(parts[:i]) for i in range(1, len(parts) + 1)} & modules
        graph[mod] = targets - {mod}
    return graph


def reachable(graph: dict[str, set[str]], start: str) -> set[str]:
    seen, todo = set(), [start]
    while todo:
        for nxt in graph.get(todo.pop(), ()):
            if nxt not in seen:
                seen.add(nxt)
                todo.append(nxt)
    return seen


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One circle per strongly connected component of more than one module (Tarjan)."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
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


def _layer(mod: str) -> str:
    parts = mod.split(".")
    return parts[1] if len(parts) > 1 else "famula_lib"


ABOVE = {
    "learner": ("world", "experiments", "artifact", PKG),
    "world": ("learner", "experiments", "artifact", PKG),
    "experiments": ("artifact",),
}
"""Per layer, the layers it must not reach (``PKG``: the root package, while it is not a leaf)."""


def upward(graph: dict[str, set[str]], layer: str) -> dict[str, list[str]]:
    """The modules of ``layer`` that reach a module of a layer in ``ABOVE[layer]``, each with the modules it reaches
    there. The root package is left out only while it imports none of our modules (a leaf that every submodule import
    runs); once it imports one, reaching it counts, as does everything it reaches."""
    neutral = set() if graph.get(PKG) else {PKG}
    bad = {m: sorted(t for t in reachable(graph, m) if _layer(t) in ABOVE[layer] and t not in neutral)
           for m in graph if _layer(m) == layer}
    return {m: b for m, b in bad.items() if b}


GRAPH = import_graph()


def test_the_graph_was_read():
    assert len(GRAPH) > 40 and "famula_lib.experiments.runs.records" in GRAPH["famula_lib.experiments.runs.sweep_tasks"]


def test_there_is_no_circle():
    assert cycles(GRAPH) == []


def test_the_root_package_imports_none_of_ours():
    assert GRAPH[PKG] == set()


def test_the_learner_reaches_neither_the_world_nor_anything_above_it():
    assert upward(GRAPH, "learner") == {}


def test_the_world_reaches_nothing_above_it():
    assert upward(GRAPH, "world") == {}


def test_the_experiments_never_reach_the_notebook_runner():
    assert upward(GRAPH, "experiments") == {}


def test_the_checks_can_fail(tmp_path):
    pkg = tmp_path / "famula_lib"
    for sub in ("learner", "world"):
        (pkg / sub).mkdir(parents=True)
        (pkg / sub / "__init__.py").write_text("")
    (pkg / "__init__.py").write_text("from famula_lib.world import env\n")
    (pkg / "world" / "env.py").write_text("def f():\n    from famula_lib.learner.agent import A\n")
    (pkg / "learner" / "agent.py").write_text("import famula_lib.learner.net\nA = 1\n")
    (pkg / "learner" / "net.py").write_text("from ..world import env\n")
    graph = import_graph(tmp_path)
    assert graph["famula_lib.learner.agent"] == {"famula_lib", "famula_lib.learner", "famula_lib.learner.net"}
    assert "famula_lib.world.env" in graph["famula_lib.learner.net"]  # relative import, resolved
    assert "famula_lib.learner.agent" in graph["famula_lib.world.env"]  # an import inside a function counts
    assert cycles(graph)  # learner.net -> world.env -> learner.agent -> learner.net
    assert "famula_lib.world.env" in reachable(graph, "famula_lib.learner.agent")
    # a root that imports one of ours is a way up: every learner module reaches it, and the world through it
    assert graph[PKG] and set(upward(graph, "learner")) == {"famula_lib.learner.agent", "famula_lib.learner.net"}
    assert {PKG, "famula_lib.world.env"} <= set(upward(graph, "learner")["famula_lib.learner.agent"])
    assert PKG in upward(graph, "world")["famula_lib.world.env"]

    # a root that imports none of ours is a leaf: reaching it is no violation, reaching the world still is
    (pkg / "__init__.py").write_text("import gymnasium\nENV_ID = 'x'\n")
    (pkg / "world" / "env.py").write_text("from famula_lib import ENV_ID\n")
    (pkg / "world" / "scan.py").write_text("def f():\n    import famula_lib.learner\n")
    graph = import_graph(tmp_path)
    assert graph[PKG] == set() and graph["famula_lib.world.env"] == {PKG}
    assert not cycles(graph)
    assert upward(graph, "learner") == {"famula_lib.learner.agent": ["famula_lib.world", "famula_lib.world.env"],
                                        "famula_lib.learner.net": ["famula_lib.world", "famula_lib.world.env"]}
    assert upward(graph, "world") == {"famula_lib.world.scan": ["famula_lib.learner"]}


# The rooms of experiments/ (issue "house, second pass"): each room imports only the rooms below it.

ROOMS = ["registry", "runs", "reading", "studies", "beyond", "paper", "command"]
"""The rooms of ``famula_lib.experiments``, lowest first: a module of room i imports rooms <= i only."""

MAX_MODULES_PER_FOLDER = 12


def _room(mod: str) -> str | None:
    """The room of a module under ``famula_lib.experiments`` (``None``: not under a room, or not in experiments)."""
    parts = mod.split(".")
    return parts[2] if len(parts) > 2 and parts[:2] == [PKG, "experiments"] else None


def uphill(graph: dict[str, set[str]], rooms: list[str] = ROOMS) -> dict[str, list[str]]:
    """Module -> the modules of a room above its own that it imports (anywhere in its body)."""
    bad = {m: sorted(t for t in targets if _room(t) in rooms and rooms.index(_room(t)) > rooms.index(_room(m)))
           for m, targets in graph.items() if _room(m) in rooms}
    return {m: b for m, b in bad.items() if b}


def crowded(root: Path = ROOT, package: str = PKG, most: int = MAX_MODULES_PER_FOLDER) -> dict[str, int]:
    """Folder -> its number of modules (``__init__`` not counted), for each folder holding more than ``most``."""
    counts = {str(d.relative_to(root)): len([p for p in d.glob("*.py") if p.name != "__init__.py"])
              for d in [root / package, *(root / package).rglob("*")] if d.is_dir() and d.name != "__pycache__"}
    return {d: n for d, n in counts.items() if n > most}


def test_every_experiment_module_lives_in_a_room():
    experiments = {m for m in GRAPH if m.startswith(f"{PKG}.experiments.")}
    assert experiments and {_room(m) for m in experiments} == set(ROOMS)
    assert all(len(m.split(".")) == 4 or m == f"{PKG}.experiments.{_room(m)}" for m in experiments)


def test_the_rooms_import_only_downward():
    assert uphill(GRAPH) == {}


def test_a_room_imports_nothing_when_imported():
    for room in ["", *(f"/{r}" for r in ROOMS)]:
        tree = ast.parse((ROOT / PKG / f"experiments{room}" / "__init__.py").read_text())
        assert [type(n) for n in tree.body] == [ast.Expr] and ast.get_docstring(tree), room


def test_no_folder_holds_more_than_twelve_modules():
    assert crowded() == {}


def test_the_room_checks_can_fail(tmp_path):
    exp = tmp_path / PKG / "experiments"
    for room in ("low", "high"):
        (exp / room).mkdir(parents=True)
        (exp / room / "__init__.py").write_text('"""A room."""\n')
    (tmp_path / PKG / "__init__.py").write_text("")
    (exp / "__init__.py").write_text("")
    (exp / "high" / "top.py").write_text("from famula_lib.experiments.low.base import X\n")
    (exp / "low" / "base.py").write_text("X = 1\ndef f():\n    from famula_lib.experiments.high import top\n")
    graph = import_graph(tmp_path)
    assert uphill(graph, ["low", "high"]) == {"famula_lib.experiments.low.base": ["famula_lib.experiments.high",
                                                                                 "famula_lib.experiments.high.top"]}
    assert uphill(graph, ["high", "low"]) == {"famula_lib.experiments.high.top": ["famula_lib.experiments.low",
                                                                                 "famula_lib.experiments.low.base"]}
    for i in range(3):
        (exp / "low" / f"m{i}.py").write_text("")
    assert crowded(tmp_path, most=3) == {"famula_lib/experiments/low": 4}


# A learner that knows no task (issue "house, third pass", item 2): the learner names the world in no string, and no
# module of the package imports by a string, which the graph above could not see.

WORLD_NAMES = ("famula/", "ClockTable", "SetTheClock")
"""What names the world in a string: its registered Gymnasium ids and its environments' classes."""

OTHER_LAYERS = tuple(f"{PKG}.{layer}" for layer in ("world", "experiments", "artifact"))
"""A string naming one of these modules outside a docstring (a cross-reference) could be imported by it."""

STRING_IMPORTS = ("importlib", "__import__", "import_module")


def _docstrings(tree: ast.AST) -> set[int]:
    """The ids of the docstring nodes of a module, its classes and its functions."""
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) and isinstance(first.value.value, str):
                out.add(id(first.value))
    return out


def clock_info_keys() -> frozenset[str]:
    """The keys of the clock table's ``info`` (at reset and after a step): what only the world's recorder reads."""
    from famula_lib.world.env import ClockTableEnv

    env = ClockTableEnv(max_steps=2)
    _, info = env.reset(seed=0)
    return frozenset(info) | frozenset(env.step(5)[4])


def world_names(root: Path = ROOT, package: str = PKG, layer: str = "learner",
                info_keys: frozenset[str] = frozenset()) -> dict[str, list[str]]:
    """Module of ``layer`` -> the strings in it that name the world: any string (docstrings too) holding one of
    :data:`WORLD_NAMES`, and any string outside a docstring that names a module of :data:`OTHER_LAYERS` or is one of
    ``info_keys`` (reading the task's ``info``)."""
    bad = {}
    for path in sorted((root / package / layer).rglob("*.py")):
        tree = ast.parse(path.read_text())
        docs = _docstrings(tree)
        found = [node.value for node in ast.walk(tree) if isinstance(node, ast.Constant) and isinstance(node.value, str)
                 and (any(w in node.value for w in WORLD_NAMES)
                      or (id(node) not in docs and (node.value in info_keys
                                                    or any(m in node.value for m in OTHER_LAYERS))))]
        if found:
            bad[module_name(path, root)] = found
    return bad


def string_imports(root: Path = ROOT, package: str = PKG) -> dict[str, list[int]]:
    """Module -> the lines where it imports by a string (``importlib``, ``__import__``, ``import_module``): an edge
    the import graph cannot see. The package's root registers its environments by string entry points, which
    Gymnasium imports only when it builds one (the root stays a leaf); those are not imports of the package."""
    bad = {}
    for path in sorted((root / package).rglob("*.py")):
        lines = []
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names = [a.name.split(".")[0] for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [(node.module or "").split(".")[0]]
            else:
                names = [node.id] if isinstance(node, ast.Name) else [node.attr] if isinstance(node, ast.Attribute) else []
            if any(n in STRING_IMPORTS for n in names):
                lines.append(node.lineno)
        if lines:
            bad[module_name(path, root)] = sorted(set(lines))
    return bad


def test_the_learner_names_no_task():
    keys = clock_info_keys()
    assert {"moving", "fingertip_position", "near_hand", "area_size"} <= keys
    assert world_names(info_keys=keys) == {}


BATCHED_PATH = tuple(f"{PKG}.learner.{m}" for m in ("agent", "kernel", "replay", "training"))


def test_the_reference_learner_reaches_nothing_of_the_batched_path():
    """``learner/reference.py`` is meant to be read top to bottom: its seeds come from ``streams``, not the trainer."""
    assert set(BATCHED_PATH) <= set(GRAPH) and not reachable(GRAPH, f"{PKG}.learner.reference") & set(BATCHED_PATH)


def test_no_module_imports_by_a_string():
    assert string_imports() == {}


def test_the_string_checks_can_fail(tmp_path):
    learner = tmp_path / PKG / "learner"
    learner.mkdir(parents=True)
    (learner / "quiet.py").write_text('"""Trained on any env; see famula_lib.world.env for the clock\'s."""\nX = "id"\n')
    (learner / "loud.py").write_text('def make():\n    """Build it."""\n    return "famula/ClockTable-v0"\n')
    (learner / "hidden.py").write_text('import importlib\nenv = importlib.import_module("famula_lib.world.env")\n')
    (learner / "sly.py").write_text('def f():\n    return __import__("famula_lib.experiments.runs")\n')
    (learner / "nosy.py").write_text('def score(info):\n    """Reads info["moving"]."""\n    return info["moving"]\n')
    assert world_names(tmp_path, info_keys=frozenset({"moving"})) == {
        f"{PKG}.learner.loud": ["famula/ClockTable-v0"], f"{PKG}.learner.hidden": ["famula_lib.world.env"],
        f"{PKG}.learner.sly": ["famula_lib.experiments.runs"], f"{PKG}.learner.nosy": ["moving"]}
    assert string_imports(tmp_path) == {f"{PKG}.learner.hidden": [1, 2], f"{PKG}.learner.sly": [2]}
    assert import_graph(tmp_path)[f"{PKG}.learner.hidden"] == set()  # what the graph alone would miss


# Imports at module level (issue "house, third pass", item 4): an import inside a function hides what a module needs
# until it runs; in the learner and the world every import is at module level, but for a heavy or noisy dependency
# named here with its reason.

LINTED_LAYERS = ("learner", "world")
LAZY_IMPORTS: dict[tuple[str, str], str] = {
    (f"{PKG}.learner.reference", "tqdm.auto"): "in a notebook, tqdm.auto's import writes to stderr; only the "
                                                "progress bar that train_reference(progress=True) draws needs it",
}
"""(module, imported module) -> why it is imported inside a function."""


def function_imports(root: Path = ROOT, package: str = PKG, layers: tuple[str, ...] = LINTED_LAYERS,
                     allowed: dict[tuple[str, str], str] = LAZY_IMPORTS) -> dict[str, list[str]]:
    """Module of ``layers`` -> the modules it imports inside a function (or a method) and ``allowed`` does not name."""
    bad = {}
    for layer in layers:
        for path in sorted((root / package / layer).rglob("*.py")):
            mod = module_name(path, root)
            found = set()
            for fn in ast.walk(ast.parse(path.read_text())):
                if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
                    continue
                for node in ast.walk(fn):
                    if isinstance(node, ast.Import):
                        found |= {a.name for a in node.names}
                    elif isinstance(node, ast.ImportFrom):
                        found.add("." * node.level + (node.module or ""))
            found = sorted(m for m in found if (mod, m) not in allowed)
            if found:
                bad[mod] = found
    return bad


def test_the_learner_and_the_world_import_at_module_level():
    assert function_imports() == {}


def test_the_module_level_check_can_fail(tmp_path):
    world = tmp_path / PKG / "world"
    world.mkdir(parents=True)
    (world / "env.py").write_text("import math\n\nclass E:\n    def render(self):\n        from .render import draw\n"
                                  "        import numpy as np\n        return draw\n")
    (world / "ok.py").write_text("def f():\n    import shutil\n    return shutil\n")
    assert function_imports(tmp_path, allowed={(f"{PKG}.world.ok", "shutil"): "why"}) == {
        f"{PKG}.world.env": [".render", "numpy"]}


# Every lazy import says why (issue "house, third pass", imports at module level): an import inside a function, of
# any module (ours, a third party's or the standard library's: no list of heavy modules to keep up to date), carries
# on one of its lines the marker ``# lazy: <reason>``. A reason is a heavy dependency (scipy.stats, papermill, dask,
# stable_baselines3, ...) that a module which must import cheaply (the command line's dispatch, the notebook runner)
# needs on one path only, or an import with a side effect (tqdm.auto writes to stderr in a notebook). Every other
# import is at module level, and a marker on a module-level import is stale.

LAZY_MARK = re.compile(r"#\s*lazy:(.*)$")
MAX_LAZY_IMPORTS = 40
"""Lazy imports are few: past this many, hoist some or move the heavy path into a module of its own."""


def lazy_imports(root: Path = ROOT, package: str = PKG) -> tuple[dict[str, str], dict[str, list[str]]]:
    """``(lazy, bad)``: ``"path:line" -> reason`` of every marked import inside a function of ``package``, and the
    problems, ``"unmarked"`` (an import inside a function without the marker), ``"no reason"`` (a marker with an
    empty reason) and ``"at module level"`` (a marker on an import outside any function), each a list of
    ``"path:line"``."""
    lazy: dict[str, str] = {}
    bad: dict[str, list[str]] = {"unmarked": [], "no reason": [], "at module level": []}
    for path in sorted((root / package).rglob("*.py")):
        text = path.read_text()
        lines, tree = text.splitlines(), ast.parse(text)
        inside = {id(n) for fn in ast.walk(tree) if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
                  for n in ast.walk(fn)}
        for node in ast.walk(tree):
            if not isinstance(node, (ast.Import, ast.ImportFrom)):
                continue
            where = f"{path.relative_to(root)}:{node.lineno}"
            marks = [m.group(1).strip() for m in map(LAZY_MARK.search, lines[node.lineno - 1:node.end_lineno]) if m]
            if id(node) not in inside:
                if marks:
                    bad["at module level"].append(where)
            elif not marks:
                bad["unmarked"].append(where)
            elif not marks[0]:
                bad["no reason"].append(where)
            else:
                lazy[where] = marks[0]
    return lazy, {k: v for k, v in bad.items() if v}


def test_every_import_inside_a_function_says_why_it_is_lazy():
    lazy, bad = lazy_imports()
    assert bad == {}, "an import inside a function needs '# lazy: <reason>' on its line, or belongs at module level"
    assert 0 < len(lazy) <= MAX_LAZY_IMPORTS, sorted(lazy.items())


def test_the_lazy_check_can_fail(tmp_path):
    (tmp_path / PKG / "world").mkdir(parents=True)
    (tmp_path / PKG / "world" / "env.py").write_text(
        "import math  # lazy: stale\n\n\ndef render():\n    from .render import draw\n    import json\n"
        "    import torch  # lazy:   \n    from famula_lib.learner import (  # lazy: the learner is heavy\n"
        "        agent,\n    )\n    return draw\n")
    (tmp_path / PKG / "ok.py").write_text("def f():\n    import shutil  #lazy: why not\n    return shutil\n")
    lazy, bad = lazy_imports(tmp_path)
    assert bad == {"unmarked": [f"{PKG}/world/env.py:5", f"{PKG}/world/env.py:6"],
                   "no reason": [f"{PKG}/world/env.py:7"], "at module level": [f"{PKG}/world/env.py:1"]}
    assert lazy == {f"{PKG}/ok.py:2": "why not", f"{PKG}/world/env.py:8": "the learner is heavy"}


# One REPO_ROOT (issue "house, third pass", item 4): famula_lib/paths.py finds the repository from its own file;
# every other module imports it from there.

def own_file_paths(root: Path = ROOT, package: str = PKG, home: str = f"{PKG}.paths") -> dict[str, list[int]]:
    """Module -> the lines where it finds a path from its own ``__file__`` (only ``home`` may)."""
    bad = {}
    for path in sorted((root / package).rglob("*.py")):
        mod = module_name(path, root)
        lines = [n.lineno for n in ast.walk(ast.parse(path.read_text())) if isinstance(n, ast.Name) and n.id == "__file__"]
        if lines and mod != home:
            bad[mod] = lines
    return bad


def test_the_repository_is_found_in_one_place():
    from famula_lib.paths import REPO_ROOT

    assert own_file_paths() == {}
    assert REPO_ROOT == ROOT  # the repository these tests read is the one the package finds


def test_the_one_place_check_can_fail(tmp_path):
    (tmp_path / PKG).mkdir()
    (tmp_path / PKG / "paths.py").write_text("from pathlib import Path\nROOT = Path(__file__).parent\n")
    (tmp_path / PKG / "plots.py").write_text("import pathlib\n\nROOT = pathlib.Path(__file__).parents[1]\n")
    assert own_file_paths(tmp_path) == {f"{PKG}.plots": [3]}


# Private names stay private (issue "house, third pass", item 4): a name with a leading underscore is imported by no
# other module of the package, but for those named here, left to the rooms being rebuilt beside this change.

PRIVATE_LEFT: dict[str, tuple[str, ...]] = {}
"""Module -> the private names of other modules it still imports (to be made public where those rooms are rebuilt)."""


def private_imports(root: Path = ROOT, package: str = PKG) -> dict[str, list[str]]:
    """Module -> the private names (``_x``, not dunders) it imports from another module of ``package``."""
    bad = {}
    for path in sorted((root / package).rglob("*.py")):
        names = sorted({a.name for n in ast.walk(ast.parse(path.read_text())) if isinstance(n, ast.ImportFrom)
                        and (n.module or "").startswith(package) for a in n.names
                        if a.name.startswith("_") and not a.name.startswith("__")})
        if names:
            bad[module_name(path, root)] = names
    return bad


def test_no_module_imports_another_ones_private_names():
    found = private_imports()
    assert {m: n for m, n in found.items() if tuple(n) != PRIVATE_LEFT.get(m)} == {}
    assert set(found) == set(PRIVATE_LEFT)  # one that was made public leaves the list


def test_the_private_check_can_fail(tmp_path):
    (tmp_path / PKG / "learner").mkdir(parents=True)
    (tmp_path / PKG / "learner" / "net.py").write_text("from famula_lib.learner.mlp import _act, __all__, relu\n")
    assert private_imports(tmp_path) == {f"{PKG}.learner.net": ["_act"]}


MAX_MODULE_LINES = 360
"""A module is read whole: one past ~350 lines is split where it holds two jobs (issue "house, third pass", item 5)."""


def long_modules(root: Path = ROOT, package: str = PKG, limit: int = MAX_MODULE_LINES) -> dict[str, int]:
    """Module -> its line count, for every module of ``package`` longer than ``limit`` lines."""
    counts = {module_name(p, root): len(p.read_text().splitlines()) for p in sorted((root / package).rglob("*.py"))}
    return {m: n for m, n in counts.items() if n > limit}


def test_no_module_is_longer_than_the_limit():
    assert long_modules() == {}


def test_the_length_check_can_fail(tmp_path):
    (tmp_path / PKG).mkdir()
    (tmp_path / PKG / "long.py").write_text("x = 1\n" * (MAX_MODULE_LINES + 1))
    (tmp_path / PKG / "short.py").write_text("x = 1\n" * MAX_MODULE_LINES)
    assert long_modules(tmp_path) == {f"{PKG}.long": MAX_MODULE_LINES + 1}


NOTEBOOK_QUIET = ("famula_lib.experiments.paper.summary", "famula_lib.experiments.paper.answer",
                  "famula_lib.experiments.paper.paper_results", "famula_lib.experiments.paper.sections",
                  "famula_lib.experiments.paper.learnability_map", "famula_lib.experiments.registry.settings")
"""Modules the notebooks import in their checked cells (``# NBVAL_CHECK_OUTPUT``) or before them."""


def test_the_reports_import_no_progress_bar_that_warns_in_a_notebook():
    """``tqdm.auto`` (optuna imports it) writes a warning with the virtual environment's path to stderr in a kernel
    without ipywidgets; in a checked cell nbval then compares that path, which differs on every clone. The report
    modules must not import it (optuna stays lazy in ``studies/optuna_search``)."""
    code = ("import sys\n" + "".join(f"import {m}\n" for m in NOTEBOOK_QUIET)
            + "print(sorted(m for m in ('tqdm.auto', 'tqdm.autonotebook', 'optuna') if m in sys.modules))")
    found = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert found.stdout.strip() == "[]", found.stdout + found.stderr
