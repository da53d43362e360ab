"""
The package's shape, read from its code by :func:`check`: every module sits in one layer and every folder in one
layer (:data:`LAYERS`); imports go only to a module's own layer or the layers below, counting imports inside
functions and dynamic ones (``importlib.import_module("...")``, ``__import__("...")``, a module's name written as a
string); the commands' packages (:data:`INDEPENDENT`) import none of each other; a private module (``_codec``) is
imported only inside its own package and a private name (``_helper``) by no other module; there is no import cycle;
an alias module (:data:`ALIASES`) only re-exports its target; and the architecture page names every module.

:func:`check` reads a tree of sources, so the tests run it on the package and on mutants of it.
"""

import ast
import configparser
import functools
import re
import sys
from collections.abc import Mapping
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "sb3_ddpg_ext"
ARCHITECTURE = PACKAGE.parent / "docs" / "architecture.rst"
ROOT = "sb3_ddpg_ext"

#: The layers, from the bottom up (``docs/architecture.rst`` lists the same). A module may import its own layer's
#: modules and the layers below. ``x.*`` is the package ``x`` and its modules: a folder is one layer, whole.
LAYERS: list[tuple[str, list[str]]] = [
    ("what every layer shares", ["common.*", "version"]),
    ("the algorithm's parts", ["schedules", "noise.*", "policies", "diagnostics.*"]),
    ("safe literals", ["literals.*"]),
    ("fast update", ["fast.*"]),
    ("model files and checkpoints", ["persistence.*"]),
    ("algorithm", ["ddpg", "ddpg_arguments"]),
    ("configuration", ["config.*", "presets"]),
    ("build and run", ["run.*"]),
    ("engine", ["distributed.*"]),
    ("statistics", ["stats.*"]),
    ("the commands' packages", ["tuning.*", "compare.*", "zoo.*"]),
    ("command line", ["cli.*"]),
]
#: Packages of one layer that import none of each other (each command's package stands on the layers below alone)
INDEPENDENT = ("tuning", "compare", "zoo")
#: Alias modules, kept for a name a saved file or a documented import path needs, and their targets. An alias only
#: re-exports its target's names and sits in its target's layer (not its folder's).
ALIASES: dict[str, str] = {
    "exploration": "noise.exploration",  # the pickles of models saved by 0.1.x name it (tests/data/ddpg_v011.zip)
    "common.safe_eval": "literals.safe_eval",  # 0.2.0's CHANGELOG names these three paths
    "common.safe_names": "literals.safe_names",
    "common.arguments": "ddpg_arguments",  # DDPG's own checks, beside the algorithm
    "compare.bootstrap": "stats.bootstrap",  # benchmarks and tests import interval_estimate from here
    "tuning.space": "config.space",  # docs/tuning.rst and docs/zoo.rst name tuning.space (0.2.0)
}
#: The package's ``__init__`` is its public face (it imports the algorithm and its parts, and the presets lazily):
#: no module of the package imports it.
FACADE = ROOT

#: A tree of sources: a file's path under the package's folder (``compare/cell.py``) -> its text
Sources = Mapping[str, str]


def package_sources(folder: Path = PACKAGE) -> dict[str, str]:
    """:return: the package's sources (every ``*.py`` under ``folder``)"""
    return {str(path.relative_to(folder)): path.read_text() for path in sorted(folder.rglob("*.py"))}


def module_name(path: str) -> str:
    """``compare/cell.py`` -> ``sb3_ddpg_ext.compare.cell``; ``compare/__init__.py`` -> ``sb3_ddpg_ext.compare``"""
    parts = [ROOT, *Path(path).with_suffix("").parts]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _short(name: str) -> str:
    return name.removeprefix(ROOT + ".")


def _resolve(target: str, known: frozenset[str]) -> str | None:
    """The package's module ``target`` names (a name in a module counts as the module), or None: not ours."""
    while target and target not in known:
        target = target.rpartition(".")[0]
    return target or None


def _string_target(node: ast.AST) -> str | None:
    return node.value if isinstance(node, ast.Constant) and isinstance(node.value, str) else None


@functools.cache
def _parse(source: str) -> ast.Module:
    return ast.parse(source)  # each mutant differs from the package in one file: the others are parsed once


@functools.cache
def imports(source: str, name: str, is_package: bool, known: frozenset[str]) -> frozenset[str]:
    """
    The package's modules ``name`` imports, anywhere in its code: import statements (at module level and inside
    functions), ``importlib.import_module("...")``/``import_module(".x", "package")``/``__import__("...")`` with
    literal arguments, and any other string that is exactly the name of one of the package's modules but the package
    itself (a table of modules imported later, a constant handed to ``import_module``).
    """
    tree = _parse(source)
    package = name if is_package else name.rpartition(".")[0]
    docstrings = {
        id(node.body[0].value)
        for node in ast.walk(tree)
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef))
        and node.body
        and isinstance(node.body[0], ast.Expr)
        and _string_target(node.body[0].value) is not None
    }
    targets: list[str] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets += [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parent = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*parent, *filter(None, [base])])
            # ``from sb3_ddpg_ext.x import y``: y may be a module of x (counted) or a name in x (x counted)
            targets += [f"{base}.{alias.name}" if f"{base}.{alias.name}" in known else base for alias in node.names]
        elif isinstance(node, ast.Call) and node.args:
            function = node.func.attr if isinstance(node.func, ast.Attribute) else getattr(node.func, "id", None)
            first = _string_target(node.args[0])
            if function in ("import_module", "__import__") and first is not None:
                anchor = _string_target(node.args[1]) if len(node.args) > 1 else None
                if function == "import_module" and first.startswith(".") and anchor:
                    level = len(first) - len(first.lstrip("."))
                    first = ".".join([*anchor.split(".")[: len(anchor.split(".")) - level + 1], first.lstrip(".")])
                targets.append(first)
        elif isinstance(node, ast.Constant) and id(node) not in docstrings and node.value in known - {ROOT}:
            targets.append(node.value)
    found = {_resolve(target, known) for target in targets}
    return frozenset(target for target in found if target is not None and target != name)


@functools.cache
def private_names_imported(source: str) -> list[str]:
    """The private names (``_x``) ``source`` imports from a module of the package, as ``_x from module``."""
    found = []
    for node in ast.walk(_parse(source)):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith(ROOT):
            found += [f"{a.name} from {node.module}" for a in node.names if _is_private(a.name)]
    return found


def _is_private(part: str) -> bool:
    return part.startswith("_") and not part.startswith("__")


def graph(sources: Sources) -> dict[str, set[str]]:
    """:return: each module's imports of the package's modules (its parent packages' ``__init__`` left out, but for
    the package's own: Python imports those first, that edge is implicit)"""
    names = {module_name(path): path for path in sources}
    known = frozenset(names)
    edges = {name: imports(sources[path], name, path.endswith("__init__.py"), known) for name, path in names.items()}
    return {
        name: {t for t in targets if t == FACADE or not name.startswith(t + ".")} for name, targets in edges.items()
    }


def layer_of(name: str) -> int | None:
    """:return: the index in :data:`LAYERS` of a module (an alias: its target's), None for a module in none"""
    short = ALIASES.get(_short(name), _short(name))
    for index, (_, patterns) in enumerate(LAYERS):
        for pattern in patterns:
            if short == pattern or (pattern.endswith(".*") and (short + ".").startswith(pattern[:-1])):
                return index
    return None


def _top(name: str) -> str:
    return _short(name).split(".")[0]


def _alias_problems(name: str, source: str) -> list[str]:
    """An alias is a docstring, ``from <target> import ...`` and ``__all__``: nothing else."""
    target = f"{ROOT}.{ALIASES[_short(name)]}"
    problems = []
    for node in _parse(source).body:
        if isinstance(node, ast.ImportFrom) and node.module == target and not node.level:
            continue
        if isinstance(node, ast.Expr) and _string_target(node.value) is not None:
            continue
        if isinstance(node, ast.Assign) and [getattr(t, "id", None) for t in node.targets] == ["__all__"]:
            continue
        problems.append(f"{name} is an alias of {target} but line {node.lineno} does more than re-export it")
    return problems


def _cycle(edges: Mapping[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for target in sorted(edges.get(node, ())):
            if state.get(target) == 1:
                return [*stack[stack.index(target) :], target]
            if target not in state and (found := visit(target)) is not None:
                return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(edges):
        if node not in state and (found := visit(node)) is not None:
            return found
    return None


def check(sources: Sources) -> list[str]:
    """
    Every rule of the package's shape, on a tree of sources.

    :param sources: the tree (:func:`package_sources`, or a mutant of it)
    :return: one line per broken rule (empty: the shape holds)
    """
    problems: list[str] = []
    names = {module_name(path): path for path in sources}
    for alias in ALIASES:
        if f"{ROOT}.{alias}" not in names:
            problems.append(f"the alias {ROOT}.{alias} of tests/test_layout.py's ALIASES does not exist")
    folders: dict[str, set[int]] = {}
    for name, path in names.items():
        if name == FACADE:
            continue
        layer = layer_of(name)
        if layer is None:
            problems.append(f"{name} is in no layer of tests/test_layout.py")
            continue
        if _short(name) in ALIASES:
            problems += _alias_problems(name, sources[path])
        elif "/" in path:
            folders.setdefault(path.rpartition("/")[0], set()).add(layer)
    for folder, layers in sorted(folders.items()):
        if len(layers) > 1:
            titles = ", ".join(LAYERS[i][0] for i in sorted(layers))
            problems.append(f"the folder {folder} is split over the layers {titles}: a folder is one layer")
    edges = graph(sources)
    for name in sorted(edges):
        here = layer_of(name)
        if name == FACADE or here is None:
            continue
        for target in sorted(edges[name]):
            if target == FACADE:
                problems.append(f"{name} imports the package's __init__")
                continue
            private = [part for part in _short(target).split(".") if _is_private(part)]
            owner = target[: target.index("." + private[0])] if private else None
            if owner is not None and not name.startswith(owner + "."):
                problems.append(f"{name} imports {target}, a private module of {owner}")
            there = layer_of(target)
            if there is not None and there > here:
                problems.append(f"{name} ({LAYERS[here][0]}) imports {target} ({LAYERS[there][0]}), a layer above")
            if _top(name) != _top(target) and {_top(name), _top(target)} <= set(INDEPENDENT):
                problems.append(f"{name} imports {target}: {', '.join(INDEPENDENT)} import none of each other")
        problems += [f"{name} imports {what}, a private name" for what in private_names_imported(sources[names[name]])]
    cycle = _cycle(edges)
    if cycle is not None:
        problems.append(f"import cycle: {' -> '.join(cycle)}")
    return problems


def test_the_package_keeps_its_shape():
    assert check(package_sources()) == []


# ----- the checker catches what it must: mutants of the package ------------------------------------------------------
def _mutant(path: str, line: str, sources: Sources | None = None) -> dict[str, str]:
    """The package's sources with ``line`` added at the end of ``path`` (a new module when there is none)."""
    tree = dict(package_sources() if sources is None else sources)
    tree[path] = tree.get(path, '"""A module of a mutant."""\n') + line + "\n"
    return tree


@pytest.fixture(scope="module")
def real() -> dict[str, str]:
    return package_sources()


@pytest.mark.parametrize(
    ("path", "line", "expected"),
    [
        (  # a command's package importing another's (same layer)
            "compare/cell.py",
            "from sb3_ddpg_ext.tuning.space import default_space",
            "compare.cell imports tuning.space: tuning, compare, zoo import none of each other",
        ),
        (
            "compare/cell.py",
            "from sb3_ddpg_ext.tuning.study import run_study",
            "compare.cell imports tuning.study: tuning, compare, zoo import none of each other",
        ),
        (
            "zoo/glue.py",
            "def f():\n    from sb3_ddpg_ext.compare import report",
            "zoo.glue imports compare.report: tuning, compare, zoo import none of each other",
        ),
        (  # a private module of another package
            "ddpg.py",
            "from sb3_ddpg_ext.persistence._codec import encode_value",
            "ddpg imports persistence._codec, a private module of persistence",
        ),
        (
            "ddpg.py",
            "from sb3_ddpg_ext.persistence import _codec",
            "ddpg imports persistence._codec, a private module of persistence",
        ),
        (  # a private name
            "run/build.py",
            "from sb3_ddpg_ext.run.folder import _now",
            "run.build imports _now from run.folder, a private name",
        ),
        (  # upwards, at module level, inside a function, dynamically
            "common/files.py",
            "from sb3_ddpg_ext import schedules",
            "common.files (what every layer shares) imports schedules (the algorithm's parts)",
        ),
        (  # DDPG's own checks sit with the algorithm, above what every layer shares
            "common/validation.py",
            "from sb3_ddpg_ext.ddpg_arguments import check_train_freq",
            "common.validation (what every layer shares) imports ddpg_arguments (algorithm), a layer above",
        ),
        (
            "ddpg.py",
            "def f():\n    import sb3_ddpg_ext.run.build",
            "ddpg (algorithm) imports run.build (build and run), a layer above",
        ),
        (
            "ddpg.py",
            "import importlib\nbuild = importlib.import_module('sb3_ddpg_ext.run.build')",
            "ddpg (algorithm) imports run.build (build and run), a layer above",
        ),
        (
            "ddpg.py",
            "from importlib import import_module\nbuild = import_module('.run.build', 'sb3_ddpg_ext')",
            "ddpg (algorithm) imports run.build (build and run), a layer above",
        ),
        (
            "policies.py",
            "cli = __import__('sb3_ddpg_ext.cli.train')",
            "policies (the algorithm's parts) imports cli.train (command line), a layer above",
        ),
        (
            "noise/base.py",
            "LATER = {'folder': 'sb3_ddpg_ext.run.folder'}",
            "noise.base (the algorithm's parts) imports run.folder (build and run), a layer above",
        ),
        (
            "fast/flat.py",
            "from ..config import entry",
            "fast.flat (fast update) imports config.entry (configuration), a layer above",
        ),
        (
            "run/build.py",
            "import sb3_ddpg_ext",
            "run.build imports the package's __init__",
        ),
        (  # a module in no layer, an alias that does more than re-export
            "helpers.py",
            "",
            "helpers is in no layer of tests/test_layout.py",
        ),
        (
            "exploration.py",
            "X = 1",
            "exploration is an alias of noise.exploration but line",
        ),
        (
            "persistence/manifest.py",
            "from sb3_ddpg_ext.persistence import checkpoint\nfrom sb3_ddpg_ext import ddpg",
            "persistence.manifest (model files and checkpoints) imports ddpg (algorithm), a layer above",
        ),
    ],
)
def test_the_checker_reports_a_mutant(real, path, line, expected):
    problems = [problem.replace(f"{ROOT}.", "") for problem in check(_mutant(path, line, real))]
    assert [p for p in problems if p.startswith(expected)], problems


def test_the_checker_reports_a_cycle_and_a_split_folder(real, monkeypatch):
    tree = _mutant("run/folder.py", "def f():\n    from sb3_ddpg_ext.run import training", real)
    assert [p for p in check(tree) if p.startswith("import cycle: ")]
    split = [("seeding", ["common.seeding"]), *LAYERS]  # common/seeding.py a layer below the rest of common/
    monkeypatch.setattr(sys.modules[__name__], "LAYERS", split)
    assert [p for p in check(real) if p.startswith("the folder common is split over the layers seeding, what every")]


# ----- what the package loads, what the page draws, what it installs ------------------------------------------------
def test_importing_the_algorithm_loads_neither_the_reader_nor_the_run_folders():
    import subprocess

    code = "import sys, sb3_ddpg_ext; print(' '.join(sorted(m for m in sys.modules if m.startswith('sb3_ddpg_ext'))))"
    loaded = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert "sb3_ddpg_ext.ddpg" in loaded
    assert not [m for m in loaded if m.startswith(("sb3_ddpg_ext.config", "sb3_ddpg_ext.run", "sb3_ddpg_ext.cli"))]


def drawn_tree() -> set[str]:
    """The files of the tree drawn in ``docs/architecture.rst`` (two spaces an indentation level), as paths."""
    page = ARCHITECTURE.read_text()
    block = page[page.index("    sb3_ddpg_ext/\n") :].split("\n\n")[0].splitlines()
    drawn, folders = set(), []
    for line in block[1:]:
        indent = len(line) - len(line.lstrip(" "))
        name = line.split()[0]
        if not (name.endswith("/") or name.endswith(".py")) or indent % 2:
            continue  # a description's continuation
        depth = indent // 2 - 3  # entries of sb3_ddpg_ext/ are indented by 6
        if depth < 0 or depth > len(folders):
            continue
        del folders[depth:]
        if name.endswith("/"):
            folders.append(name.rstrip("/"))
        else:
            drawn.add("/".join([*folders, name]))
    return drawn


def test_the_architecture_page_draws_every_module():
    actual = set(package_sources())
    drawn = drawn_tree()
    assert sorted(actual - drawn) == [], "modules missing from docs/architecture.rst"
    assert sorted(drawn - actual) == [], "docs/architecture.rst draws modules that do not exist"


def drawn_layers() -> list[list[str]]:
    """The layers the page lists (``#.`` items of "The layers"), each as the folders and modules it names before
    its colon, in :data:`LAYERS`' form (``common/`` -> ``common.*``, ``version.py`` -> ``version``)."""
    page = ARCHITECTURE.read_text()
    section = page[page.index("The layers\n") :].split("\nImporting ")[0]
    items = re.split(r"^#\. ", section, flags=re.M)[1:]
    layers = []
    for item in items:
        head = item.split(":")[0]
        names = re.findall(r"``([\w/.]+)``", head)
        layers.append([n[:-1].replace("/", ".") + ".*" if n.endswith("/") else n.removesuffix(".py") for n in names])
    return layers


def test_the_architecture_page_lists_the_layers():
    assert drawn_layers() == [patterns for _, patterns in LAYERS]


def test_install_requires_holds_only_what_is_used():
    config = configparser.ConfigParser()
    config.read(PACKAGE.parent / "setup.cfg")
    requires = [r.strip() for r in config["options"]["install_requires"].splitlines() if r.strip()]
    names = {re.split(r"[<>=\[ ]", r)[0].lower() for r in requires if not r.startswith("#")}
    source = "\n".join(package_sources().values())
    imported = {name for name in re.findall(r"^\s*(?:from|import) (\w+)", source, flags=re.M)}
    # Needed by SB3 features the train command uses (TensorBoard logging, the progress bar), not imported by us
    through_sb3 = {"tensorboard", "rich", "tqdm"}
    module_of = {"pyyaml": "yaml", "stable-baselines3": "stable_baselines3"}
    unused = {name for name in names - through_sb3 if module_of.get(name, name) not in imported}
    assert unused == set()
    assert not {"matplotlib", "pandas"} & names  # plots and tables belong to the tune/compare extras
