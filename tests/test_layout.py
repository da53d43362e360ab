"""The package's shape: modules of one concern, small, importing only downwards (no import cycle)."""

import ast
import configparser
import re
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "sb3_ddpg_ext"
MAX_LINES = 500


def modules() -> dict[str, Path]:
    found = {}
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        found[name] = path
    return found


def top_level_imports(path: Path, name: str, known: set[str]) -> set[str]:
    """The package's modules imported when ``name`` is imported (imports inside functions are not counted)."""
    tree = ast.parse(path.read_text())
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    imported: set[str] = set()
    for node in tree.body:
        targets: list[str] = []
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(
                    [*package.split(".")[: len(package.split(".")) - node.level + 1], *filter(None, [base])]
                )
            targets = [base] + [f"{base}.{alias.name}" for alias in node.names]
        for target in targets:
            while target and target not in known:
                target = target.rpartition(".")[0]
            if target and target != name:
                imported.add(target)
    return imported


def test_no_module_is_over_500_lines():
    sizes = {name: len(path.read_text().splitlines()) for name, path in modules().items()}
    assert {name: n for name, n in sizes.items() if n > MAX_LINES} == {}


def test_no_import_cycle():
    found = modules()
    graph = {name: top_level_imports(path, name, set(found)) for name, path in found.items()}
    # a package imports its parent packages' __init__ first: that edge is implicit, not a cycle
    for name in graph:
        graph[name] = {target for target in graph[name] if not name.startswith(target + ".")}
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> None:
        state[node] = 1
        stack.append(node)
        for target in sorted(graph[node]):
            if state.get(target) == 1:
                cycle = [*stack[stack.index(target) :], target]
                raise AssertionError(f"import cycle: {' -> '.join(cycle)}")
            if target not in state:
                visit(target)
        stack.pop()
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node)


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
