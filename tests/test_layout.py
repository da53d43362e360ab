"""
The package's shape, read from its code: every module sits in one layer, imports (at module level or inside a
function alike) go only to its own layer or the layers below, there is no import cycle, and the architecture page
names every module.
"""

import ast
import configparser
import re
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "sb3_ddpg_ext"
ARCHITECTURE = PACKAGE.parent / "docs" / "architecture.rst"

#: The layers, from the bottom up (``docs/architecture.rst`` draws the same). A module may import its own layer's
#: modules and the layers below; a name ending in ``.*`` is a package and its modules.
LAYERS: list[tuple[str, list[str]]] = [
    ("errors and constants", ["common.errors", "common.constants", "version"]),
    ("checks", ["common.validation", "common.files"]),
    ("shared rules", ["common.arguments", "common.guard", "common.seeding", "schedules"]),
    ("safe literals", ["common.safe_names", "common.safe_eval", "common"]),
    ("algorithm parts", ["noise.*", "policies", "diagnostics.*", "exploration"]),
    ("fast update", ["fast.*"]),
    (
        "model files",
        ["persistence.manifest", "persistence._codec", "persistence._state", "persistence._bounds", "persistence"],
    ),
    ("algorithm", ["ddpg"]),
    ("configuration", ["config.*", "presets", "persistence.checkpoint", "persistence.resume_logs"]),
    ("build and run", ["run.*"]),
    ("engine", ["distributed.*"]),
    ("tuning, comparison, Zoo", ["tuning.*", "compare.*", "zoo.*"]),
    ("commands", ["cli.*"]),
]
#: The package's ``__init__`` is its public face (it imports the algorithm and its parts, and the presets lazily):
#: no module of the package imports it.
FACADE = "sb3_ddpg_ext"


def modules() -> dict[str, Path]:
    found = {}
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        found[name] = path
    return found


def imports(path: Path, name: str, known: set[str]) -> set[str]:
    """The package's modules ``name`` imports, anywhere in its code (inside functions too)."""
    tree = ast.parse(path.read_text())
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    imported: set[str] = set()
    for node in ast.walk(tree):
        targets: list[str] = []
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(
                    [*package.split(".")[: len(package.split(".")) - node.level + 1], *filter(None, [base])]
                )
            # ``from sb3_ddpg_ext.x import y``: y may be a module of x (counted) or a name in x (x counted)
            targets = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in known else base for alias in node.names]
        for target in targets:
            while target and target not in known:
                target = target.rpartition(".")[0]
            if target and target != name:
                imported.add(target)
    return imported


def graph() -> dict[str, set[str]]:
    found = modules()
    edges = {name: imports(path, name, set(found)) for name, path in found.items()}
    # a module imports its parent packages' __init__ first: that edge is implicit, not one of its imports
    return {name: {t for t in targets if not name.startswith(t + ".")} for name, targets in edges.items()}


def layer_of(name: str) -> int:
    short = name.removeprefix("sb3_ddpg_ext.")
    for index, (_, patterns) in enumerate(LAYERS):
        for pattern in patterns:
            if short == pattern or (pattern.endswith(".*") and (short + ".").startswith(pattern[:-1])):
                return index
    raise AssertionError(f"{name} is in no layer of tests/test_layout.py")


def test_every_module_is_in_one_layer():
    for name in modules():
        if name != FACADE:
            layer_of(name)


def test_imports_run_downwards():
    wrong = []
    for name, targets in graph().items():
        if name == FACADE:
            continue
        for target in targets:
            if target == FACADE:
                wrong.append(f"{name} imports the package's __init__")
            elif layer_of(target) > layer_of(name):
                here, there = LAYERS[layer_of(name)][0], LAYERS[layer_of(target)][0]
                wrong.append(f"{name} ({here}) imports {target} ({there}), a layer above")
    assert wrong == []


def test_no_import_cycle():
    edges = graph()
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> None:
        state[node] = 1
        stack.append(node)
        for target in sorted(edges[node]):
            if state.get(target) == 1:
                cycle = [*stack[stack.index(target) :], target]
                raise AssertionError(f"import cycle: {' -> '.join(cycle)}")
            if target not in state:
                visit(target)
        stack.pop()
        state[node] = 2

    for node in sorted(edges):
        if node not in state:
            visit(node)


def test_the_layer_test_sees_imports_inside_functions(tmp_path):
    source = tmp_path / "module.py"
    source.write_text("def f():\n    from sb3_ddpg_ext.run import build\n    import sb3_ddpg_ext.cli\n")
    found = imports(source, "sb3_ddpg_ext.x", {"sb3_ddpg_ext.run", "sb3_ddpg_ext.run.build", "sb3_ddpg_ext.cli"})
    assert found == {"sb3_ddpg_ext.run.build", "sb3_ddpg_ext.cli"}


def test_no_private_name_is_imported_from_another_module():
    crossing = []
    for name, path in modules().items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("sb3_ddpg_ext"):
                private = [a.name for a in node.names if a.name.startswith("_") and not a.name.startswith("__")]
                if private:
                    crossing.append(f"{name} imports {', '.join(private)} from {node.module}")
    assert crossing == []


def test_importing_the_algorithm_loads_neither_the_reader_nor_the_run_folders():
    import subprocess
    import sys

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
    actual = {str(path.relative_to(PACKAGE)) for path in modules().values()}
    drawn = drawn_tree()
    assert sorted(actual - drawn) == [], "modules missing from docs/architecture.rst"
    assert sorted(drawn - actual) == [], "docs/architecture.rst draws modules that do not exist"


def test_install_requires_holds_only_what_is_used():
    config = configparser.ConfigParser()
    config.read(PACKAGE.parent / "setup.cfg")
    requires = [r.strip() for r in config["options"]["install_requires"].splitlines() if r.strip()]
    names = {re.split(r"[<>=\[ ]", r)[0].lower() for r in requires if not r.startswith("#")}
    source = "\n".join(path.read_text() for path in modules().values())
    imported = {name for name in re.findall(r"^\s*(?:from|import) (\w+)", source, flags=re.M)}
    # Needed by SB3 features the train command uses (TensorBoard logging, the progress bar), not imported by us
    through_sb3 = {"tensorboard", "rich", "tqdm"}
    module_of = {"pyyaml": "yaml", "stable-baselines3": "stable_baselines3"}
    unused = {name for name in names - through_sb3 if module_of.get(name, name) not in imported}
    assert unused == set()
    assert not {"matplotlib", "pandas"} & names  # plots and tables belong to the tune/compare extras
