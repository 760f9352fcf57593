"""hexlink's import rules, checked on the source with :mod:`ast` (tests/test_layering.py).

Every ``import`` and ``from ... import`` statement of every module under the given
top-level packages counts: at module level, inside functions (lazy imports), inside
``try``/``if`` blocks, and relative ones (resolved against the importing module's package).
``importlib.import_module("a.b")`` and ``__import__("a.b")`` with a literal module name count
as imports too. A module name that is only a string in a table (``Subcommand("bench",
"sim.bench", ...)``) is not an import and is not counted.

Imports under ``if TYPE_CHECKING:`` never run; they are exempt from the cycle rule only
(mypy and readers still see them, so every other rule applies to them).

Each rule is a pure function ``rule(root, package_names) -> list[Violation]``: ``root`` is
the directory holding the packages, ``package_names`` the top-level packages that make up
the project (``("hexlink", "sim")``). The tests run each rule on the checkout and on small
planted trees, so that each one is seen to fail.
"""

from __future__ import annotations

import ast
import sys
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from itertools import pairwise
from pathlib import Path

__all__ = [
    "ALL_RULES",
    "Import",
    "Violation",
    "cli_imported_by_library",
    "collect_imports",
    "control_imports_outside_contract",
    "hexlink_imports_sim",
    "import_cycles",
    "is_cli_module",
    "logs_reach_link_or_companion",
    "mission_imports_link_or_vehicle",
    "project_modules",
    "sockets_outside_io_modules",
]


@dataclass(frozen=True)
class Import:
    """One import statement (one name of it), resolved to a module name.

    ``target`` is the module the statement loads: for ``from pkg import name`` it is
    ``pkg.name`` when that is a module of the project, else ``pkg``. ``lazy``: inside a
    function; ``type_checking``: under ``if TYPE_CHECKING:``.
    """

    importer: str
    path: Path
    line: int
    target: str
    lazy: bool
    type_checking: bool


@dataclass(frozen=True)
class Violation:
    """A broken rule at ``path:line`` (``path`` relative to the checked root)."""

    rule: str
    path: str
    line: int
    message: str

    def __str__(self) -> str:
        return f"{self.path}:{self.line}: {self.message} (rule: {self.rule})"


# --- the module tree ----------------------------------------------------------------------


def project_modules(root: Path, package_names: Sequence[str]) -> dict[str, Path]:
    """Every module under ``root/<package>`` for each package name: dotted name -> file."""
    modules: dict[str, Path] = {}
    for package in package_names:
        base = root / package
        for path in sorted(base.rglob("*.py")):
            rel = path.relative_to(root)
            if "__pycache__" in rel.parts:
                continue
            parts = list(rel.with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            modules[".".join(parts)] = path
    return modules


def _is_under(name: str, prefix: str) -> bool:
    """``name`` is module ``prefix`` or a module inside package ``prefix``."""
    return name == prefix or name.startswith(prefix + ".")


def _top(name: str) -> str:
    return name.split(".", 1)[0]


def _resolve(name: str, modules: dict[str, Path]) -> str:
    """A project module name as the longest prefix that exists in the tree (an import of
    ``pkg.mod.Class`` spelled through ``import_module`` loads ``pkg.mod``); unchanged if none
    exists, so that an import of a module that is not (or no longer) there still counts."""
    parts = name.split(".")
    for end in range(len(parts), 0, -1):
        candidate = ".".join(parts[:end])
        if candidate in modules:
            return candidate
    return name


def _is_type_checking_test(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


class _ImportVisitor(ast.NodeVisitor):
    def __init__(self, importer: str, is_package: bool, path: Path, modules: dict[str, Path],
                 project: tuple[str, ...]):
        self.importer = importer
        self.package = importer if is_package else importer.rpartition(".")[0]
        self.path = path
        self.modules = modules
        self.project = project
        self.function_depth = 0
        self.type_checking_depth = 0
        self.found: list[Import] = []

    def _add(self, node: ast.AST, target: str) -> None:
        if _top(target) in self.project:
            target = _resolve(target, self.modules)
        self.found.append(Import(self.importer, self.path, getattr(node, "lineno", 0), target,
                                 lazy=self.function_depth > 0,
                                 type_checking=self.type_checking_depth > 0))

    def _function(self, node: ast.AST) -> None:
        self.function_depth += 1
        self.generic_visit(node)
        self.function_depth -= 1

    visit_FunctionDef = visit_AsyncFunctionDef = visit_Lambda = _function

    def visit_If(self, node: ast.If) -> None:
        if _is_type_checking_test(node.test):
            self.type_checking_depth += 1
            for child in node.body:
                self.visit(child)
            self.type_checking_depth -= 1
            for child in node.orelse:
                self.visit(child)
        else:
            self.generic_visit(node)

    def visit_Import(self, node: ast.Import) -> None:
        for alias in node.names:
            self._add(node, alias.name)

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
        if node.level:
            # Relative: level 1 is this module's package, each further dot one package up.
            anchor = self.package.split(".") if self.package else []
            keep = len(anchor) - (node.level - 1)
            base = ".".join(anchor[:max(keep, 0)] + ([node.module] if node.module else []))
        else:
            base = node.module or ""
        targets: dict[str, None] = {}  # one entry per module loaded, in order
        for alias in node.names:
            submodule = f"{base}.{alias.name}" if base else alias.name
            # ``from pkg import mod`` loads pkg.mod when mod is a module; else a name of pkg.
            targets[submodule if submodule in self.modules else base] = None
        for target in targets:
            self._add(node, target)

    def visit_Call(self, node: ast.Call) -> None:
        func = node.func
        name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", None)
        if (name in ("import_module", "__import__") and node.args
                and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)
                and not node.args[0].value.startswith(".")):
            self._add(node, node.args[0].value)
        self.generic_visit(node)


def collect_imports(root: Path, package_names: Sequence[str]) -> list[Import]:
    """Every import of every module under the packages, in file and line order."""
    modules = project_modules(root, package_names)
    found: list[Import] = []
    for name, path in modules.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        visitor = _ImportVisitor(name, path.name == "__init__.py", path.relative_to(root),
                                 modules, tuple(package_names))
        visitor.visit(tree)
        found.extend(visitor.found)
    return found


def _violation(rule: str, imp: Import, message: str) -> Violation:
    return Violation(rule, imp.path.as_posix(), imp.line, message)


def _how(imp: Import) -> str:
    kind = "lazily imports" if imp.lazy else "imports"
    return f"{imp.importer} {kind} {imp.target}" + (" (under TYPE_CHECKING)" if imp.type_checking else "")


# --- the rules ----------------------------------------------------------------------------

# hexlink.control's allowed hexlink imports: the state, frames, airframe data, the
# flight-plan contract, the pickling helper, and itself.
CONTROL_ALLOWED = ("hexlink.state", "hexlink.geometry", "hexlink.airframe", "hexlink.flight_plan",
                   "hexlink.pickling", "hexlink.control")
# Modules that read or report logs and must run without the MAVLink link or the companion.
LOG_MODULES = ("hexlink.tlog", "hexlink.log_preamble", "hexlink.replay", "hexlink.report", "hexlink.log_offsets",
               "hexlink.log_failures", "hexlink.report_plots")
LOG_FORBIDDEN = ("hexlink.link", "hexlink.companion")
# The only modules that may touch sockets or an event loop.
IO_MODULES = ("hexlink.link", "sim.plant")
IO_IMPORTS = ("socket", "select", "selectors", "asyncio")
CLI_MODULES = ("hexlink.cli", "hexlink.cli_support", "hexlink.gcs_commands", "sim.cli")


def is_cli_module(name: str) -> bool:
    """A command-line module: the two scripts, their shared support, the ground-station
    commands, and every module named ``command`` or ``*_command``."""
    last = name.rpartition(".")[2]
    return name in CLI_MODULES or last == "command" or last.endswith("_command")


def hexlink_imports_sim(root: Path, package_names: Sequence[str]) -> list[Violation]:
    """Nothing under hexlink/ imports sim (hexlink is what flies; sim stands in for the world)."""
    rule = "hexlink never imports sim"
    return [_violation(rule, imp, _how(imp)) for imp in collect_imports(root, package_names)
            if _is_under(imp.importer, "hexlink") and _top(imp.target) == "sim"]


def control_imports_outside_contract(root: Path, package_names: Sequence[str]) -> list[Violation]:
    """hexlink/control/ imports, of the project, only its allowed modules (CONTROL_ALLOWED)."""
    rule = "hexlink.control imports only " + ", ".join(CONTROL_ALLOWED)
    return [_violation(rule, imp, _how(imp)) for imp in collect_imports(root, package_names)
            if _is_under(imp.importer, "hexlink.control") and _top(imp.target) in package_names
            and not any(_is_under(imp.target, allowed) for allowed in CONTROL_ALLOWED)]


def mission_imports_link_or_vehicle(root: Path, package_names: Sequence[str]) -> list[Violation]:
    """hexlink/mission/ imports neither hexlink.link nor hexlink.vehicle (nor inside them)."""
    rule = "hexlink.mission imports neither hexlink.link nor hexlink.vehicle"
    return [_violation(rule, imp, _how(imp)) for imp in collect_imports(root, package_names)
            if _is_under(imp.importer, "hexlink.mission")
            and (_is_under(imp.target, "hexlink.link") or _is_under(imp.target, "hexlink.vehicle"))]


def cli_imported_by_library(root: Path, package_names: Sequence[str]) -> list[Violation]:
    """Only CLI modules (is_cli_module) import CLI modules."""
    rule = "only CLI modules import CLI modules"
    return [_violation(rule, imp, f"library module {_how(imp)}, a CLI module")
            for imp in collect_imports(root, package_names)
            if _top(imp.target) in package_names and is_cli_module(imp.target)
            and not is_cli_module(imp.importer)]


def sockets_outside_io_modules(root: Path, package_names: Sequence[str]) -> list[Violation]:
    """Only hexlink.link and sim.plant import socket, select, selectors or asyncio."""
    rule = "only " + " and ".join(IO_MODULES) + " import " + "/".join(IO_IMPORTS)
    return [_violation(rule, imp, _how(imp)) for imp in collect_imports(root, package_names)
            if _top(imp.target) in IO_IMPORTS and imp.importer not in IO_MODULES]


# An edge of the module graph: the import that makes it, or None for the implicit edge from
# a module to its package (loading a.b runs a/__init__.py first).
_Graph = dict[str, dict[str, "Import | None"]]


def _graph(imports: Iterable[Import], package_names: Sequence[str], *, implicit_packages: bool,
           modules: dict[str, Path]) -> _Graph:
    graph: _Graph = {}
    for imp in imports:
        if _top(imp.target) in package_names and imp.target != imp.importer:
            graph.setdefault(imp.importer, {}).setdefault(imp.target, imp)
            graph.setdefault(imp.target, {})
    if implicit_packages:
        for name in list(graph) + list(modules):
            parent = name.rpartition(".")[0]
            if parent and parent in modules:
                graph.setdefault(name, {}).setdefault(parent, None)
                graph.setdefault(parent, {})
    return graph


def _hop(source: str, target: str, edge: Import | None) -> str:
    where = f"{edge.path.as_posix()}:{edge.line}" if edge is not None else "its package"
    return f"{source} -> {target} ({where})"


def logs_reach_link_or_companion(root: Path, package_names: Sequence[str]) -> list[Violation]:
    """hexlink.tlog, log_preamble, replay and report load (directly, transitively, lazily)
    neither hexlink.link nor hexlink.companion: log tools run without the live side."""
    rule = ", ".join(LOG_MODULES) + " never load " + " or ".join(LOG_FORBIDDEN)
    modules = project_modules(root, package_names)
    graph = _graph(collect_imports(root, package_names), package_names, implicit_packages=True,
                   modules=modules)
    found: list[Violation] = []
    for source in LOG_MODULES:
        if source not in graph:
            continue
        # Breadth first: the shortest chain to each forbidden module.
        parent: dict[str, str] = {source: source}
        queue = deque([source])
        reported: set[str] = set()
        while queue:
            here = queue.popleft()
            for there in sorted(graph[here]):
                if there in parent:
                    continue
                parent[there] = here
                hit = next((f for f in LOG_FORBIDDEN if _is_under(there, f)), None)
                if hit is not None:
                    if hit not in reported:
                        reported.add(hit)
                        chain = [there]
                        while chain[-1] != source:
                            chain.append(parent[chain[-1]])
                        chain.reverse()
                        hops = [_hop(a, b, graph[a][b]) for a, b in pairwise(chain)]
                        first = graph[chain[0]][chain[1]]
                        path = (first.path.as_posix() if first is not None
                                else modules[source].relative_to(root).as_posix())
                        found.append(Violation(rule, path, first.line if first is not None else 1,
                                               f"{source} loads {there}: " + ", ".join(hops)))
                    continue  # the forbidden module's own imports are not the log module's fault
                queue.append(there)
    return found


def _strongly_connected(graph: _Graph) -> list[list[str]]:
    """Tarjan's algorithm, iterative (no recursion limit on deep graphs)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    components: list[list[str]] = []
    counter = 0
    for start in sorted(graph):
        if start in index:
            continue
        work: list[tuple[str, Iterator[str]]] = [(start, iter(sorted(graph[start])))]
        index[start] = low[start] = counter
        counter += 1
        stack.append(start)
        on_stack.add(start)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                components.append(sorted(component))
    return components


def _shortest_cycle(graph: _Graph, start: str, members: set[str]) -> list[str]:
    parent: dict[str, str] = {}
    queue = deque([start])
    while queue:
        here = queue.popleft()
        for there in sorted(graph[here]):
            if there not in members:
                continue
            if there == start:
                chain = [here]
                while chain[-1] != start:
                    chain.append(parent[chain[-1]])
                return [*reversed(chain), start]
            if there not in parent:
                parent[there] = here
                queue.append(there)
    raise AssertionError(f"{start} is in a strongly connected component but on no cycle")


def import_cycles(root: Path, package_names: Sequence[str]) -> list[Violation]:
    """No import cycles among the project's modules (lazy imports included; TYPE_CHECKING
    imports, which never run, excluded). Each cycle is reported once, as the shortest
    cycle through each module of a strongly connected group."""
    rule = "no import cycles"
    imports = [imp for imp in collect_imports(root, package_names) if not imp.type_checking]
    graph = _graph(imports, package_names, implicit_packages=False, modules={})
    found: list[Violation] = []
    seen: set[tuple[str, ...]] = set()
    for component in _strongly_connected(graph):
        if len(component) < 2:
            continue
        members = set(component)
        for start in component:
            cycle = _shortest_cycle(graph, start, members)
            # The same cycle seen from another of its modules: rotate to its smallest name.
            ring = cycle[:-1]
            turn = ring.index(min(ring))
            key = tuple(ring[turn:] + ring[:turn])
            if key in seen:
                continue
            seen.add(key)
            chain = [*key, key[0]]
            edges = [graph[a][b] for a, b in pairwise(chain)]
            first = edges[0]
            assert first is not None
            where = ", ".join(f"{e.path.as_posix()}:{e.line}" for e in edges if e is not None)
            found.append(Violation(rule, first.path.as_posix(), first.line,
                                   "import cycle " + " -> ".join(chain) + f" ({where})"))
    return found


ALL_RULES: tuple[Callable[[Path, Sequence[str]], list[Violation]], ...] = (
    hexlink_imports_sim,
    control_imports_outside_contract,
    mission_imports_link_or_vehicle,
    cli_imported_by_library,
    logs_reach_link_or_companion,
    import_cycles,
    sockets_outside_io_modules,
)


def report(violations: Sequence[Violation]) -> str:
    """The violations one a line, for an assertion message."""
    return f"{len(violations)} import rule violation(s):\n" + "\n".join(f"  {v}" for v in violations)


if __name__ == "__main__":  # python tests/import_rules.py: list the checkout's violations
    ROOT = Path(__file__).resolve().parents[1]
    every = [v for rule in ALL_RULES for v in rule(ROOT, ("hexlink", "sim"))]
    print(report(every) if every else "no import rule violations")
    sys.exit(1 if every else 0)
