"""The package's architecture holds: the generic machinery never names a shipped system, and no module
imports itself back through another.

A word of one system lives in that system's folder (``smrac_ros/aircraft``, ``smrac_ros/spacecraft``);
everything else is written over the class's labels, so a plug-in gets the same stack as a shipped
system. The few places that must name the shipped systems are listed in ``ALLOWED`` with why.
"""

import ast
import re
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "smrac_ros"
SYSTEM_FOLDERS = ("aircraft", "spacecraft")
# the words of the shipped systems: their names, their inputs' names, their simulators
SYSTEM_WORDS = re.compile(r"aircraft|spacecraft|airplane|airframe|surfaces?\b|aileron|elevator|rudder|"
                          r"torquer|jsbsim|basilisk|f-16|f/a-18", re.I)
ALLOWED = {
    "__init__.py": re.compile(r"^(aircraft|spacecraft) +a shipped system"),      # the package's index of folders
    "systems/registry.py": re.compile(r'"(aircraft|spacecraft)": "smrac_ros\.\1\.'),  # the registration table
    "scenario.py": re.compile(r'Field\("system\.name", "str", "aircraft",'),      # the default scenario's system
}


def generic_modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE)
        if rel.parts[0] not in SYSTEM_FOLDERS:
            yield rel.as_posix(), path


def test_no_generic_module_names_a_shipped_systems_words():
    found = []
    for rel, path in generic_modules():
        allowed = ALLOWED.get(rel)
        for n, line in enumerate(path.read_text().splitlines(), 1):
            if SYSTEM_WORDS.search(line) and not (allowed and allowed.search(line.strip())):
                found.append(f"smrac_ros/{rel}:{n}: {line.strip()}")
    assert found == [], "a shipped system's words outside its folder:\n" + "\n".join(found)


def _module_name(path: Path) -> str:
    parts = ("smrac_ros",) + path.relative_to(PACKAGE).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path, modules: set) -> set:
    """Every module of the package that ``path`` imports, at any depth of its code (lazy imports too)."""
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(up + ([base] if base else []))
            out |= {f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base for a in node.names}
    return {m for m in out if m in modules and m != name}


def test_no_module_imports_itself_back_through_another():
    paths = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph = {m: _imports(p, set(paths)) for m, p in paths.items()}
    circles = []
    # a module is on a circle when it can reach itself (the graph is small: a search from each module)
    for start in graph:
        seen, todo = set(), list(graph[start])
        while todo:
            m = todo.pop()
            if m == start:
                circles.append(start)
                break
            if m not in seen:
                seen.add(m)
                todo.extend(graph[m])
    assert circles == [], f"modules that import themselves back through others: {sorted(circles)}"
    # the check sees the package's imports at all: the aircraft's system imports the class's machinery
    assert "smrac_ros.systems" in graph["smrac_ros.aircraft.system"] | {
        m.rsplit(".", 1)[0] for m in graph["smrac_ros.aircraft.system"]}
