"""The package's architecture, read from its source: no private name crosses a module, the
import layers of docs/ARCHITECTURE.md hold, and the import graph has no cycle."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "torch_explore"

#: Each part of the package and the parts it may import (besides itself). The ground floor
#: (exceptions and the private helper modules) is below everything. See docs/ARCHITECTURE.md.
_CORE = {"floor", "sensing", "world", "decision", "models"}
LAYERS: dict[str, set[str]] = {
    "floor": set(),
    "sensing": {"floor"},
    "world": {"floor", "sensing"},
    "models": {"floor"},  # no map, no sensor, no trainer
    "decision": {"floor", "sensing", "world"},  # the action space, sampling, MI, the oracle
    "strategies": _CORE,
    "planning": _CORE | {"strategies"},
    "simulation": _CORE | {"strategies", "planning"},
    "training": _CORE,
    "envs": _CORE | {"strategies", "planning", "simulation"},
    "plotting": _CORE | {"strategies", "planning", "simulation"},
    "experiments": _CORE | {"strategies", "planning", "simulation", "plotting"},
    "replay": _CORE | {"strategies", "planning", "plotting"},
    "carmen": {"floor", "sensing", "replay"},  # CARMEN logs into the replay's scans
    "cli": _CORE
    | {"strategies", "planning", "simulation", "training", "experiments", "replay", "carmen"}
    | {"plotting", "api"},
    "api": set(),  # torch_explore/__init__.py: the public API, may import every part
}
FLOOR = {"exceptions", "_checks", "_geometry", "_caching", "fused"}


def modules() -> dict[str, Path]:
    """``torch_explore.x.y`` -> path of every module of the package."""
    out = {}
    for p in sorted(PACKAGE.rglob("*.py")):
        parts = list(p.relative_to(PACKAGE.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = p
    return out


MODULES = modules()


def part(module: str) -> str:
    """The layer a module belongs to."""
    parts = module.split(".")
    if len(parts) == 1:
        return "api"
    return "floor" if parts[1] in FLOOR else parts[1]


def resolve(module: str, node: ast.ImportFrom) -> str:
    """The absolute module name of a ``from ... import`` in ``module``."""
    if not node.level:
        return node.module or ""
    base = module.split(".")
    if MODULES[module].name != "__init__.py":
        base = base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def imports(module: str) -> list[tuple[str, str | None, int]]:
    """``(imported module, imported name or None, line)`` of every import in ``module``."""
    tree = ast.parse(MODULES[module].read_text())
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, None, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            src = resolve(module, node)
            for a in node.names:
                sub = f"{src}.{a.name}"
                out.append((sub, None, node.lineno) if sub in MODULES else
                           (src, a.name, node.lineno))  # fmt: skip
    return [(m, n, line) for m, n, line in out if m.split(".")[0] == "torch_explore"]


def private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def package_of(module: str) -> str:
    return module if MODULES[module].name == "__init__.py" else module.rsplit(".", 1)[0]


def defined_attributes(tree: ast.Module) -> set[str]:
    """Names a module defines for its own objects: functions, classes, methods, attributes
    assigned on anything (``self._x = ...``) and names bound at any level."""
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
            out.add(node.name)
        elif isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store):
            out.add(node.attr)
        elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            out.add(node.id)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            out.add(node.target.id)
    return out


def external_names(tree: ast.Module) -> set[str]:
    """Names bound to other libraries' modules and objects (``torch``, ``np``, ...)."""
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] != "torch_explore":
                    out.add((a.asname or a.name).split(".")[0])
        elif (
            isinstance(node, ast.ImportFrom)
            and node.level == 0
            and (node.module or "").split(".")[0] != "torch_explore"
        ):
            out |= {a.asname or a.name for a in node.names}
    return out


def private_offences(module: str) -> list[str]:
    """Where ``module`` uses another module's private name."""
    offences = []
    for src, name, line in imports(module):
        if name is not None and private(name) and src != module:
            offences.append(f"{module}:{line} imports {name} from {src}")
        hidden = [p for p in src.split(".")[1:] if private(p)]
        if hidden and src in MODULES:
            # a private module is for the package that holds it (and the ground floor for all)
            owner = package_of(src)
            if not (module == owner or module.startswith(owner + ".")):
                offences.append(f"{module}:{line} imports the private module {src}")
    tree = ast.parse(MODULES[module].read_text())
    own, external = defined_attributes(tree), external_names(tree)
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and private(node.attr) and node.attr not in own:
            base = node.value
            while isinstance(base, ast.Attribute):
                base = base.value
            if isinstance(base, ast.Name) and base.id in external:
                continue  # another library's own API (torch's Sobol state, ...)
            offences.append(f"{module}:{node.lineno} reaches {ast.unparse(node)}")
    return offences


def test_no_private_name_crosses_a_module():
    offences = [o for m in MODULES for o in private_offences(m)]
    assert not offences, "private names crossing modules:\n" + "\n".join(offences)


def test_the_private_name_check_sees_offences(tmp_path, monkeypatch):
    """The check is not vacuous: it flags each kind of offence."""
    fake = {
        "torch_explore.a": tmp_path / "a.py",
        "torch_explore.b": tmp_path / "b.py",
        "torch_explore.envs._core": PACKAGE / "envs" / "_core.py",
    }
    fake["torch_explore.a"].write_text("def _hidden():\n    pass\n")
    fake["torch_explore.b"].write_text(
        "from torch_explore.a import _hidden\nfrom torch_explore.envs import _core\n"
        "import torch\n\n\ndef f(x):\n    torch._C\n    return x._state\n"
    )
    monkeypatch.setattr(__import__(__name__), "MODULES", fake)
    got = private_offences("torch_explore.b")
    assert any("imports _hidden" in o for o in got)
    assert any("private module torch_explore.envs._core" in o for o in got)
    assert any("reaches x._state" in o for o in got)
    assert not any("torch._C" in o for o in got)


@pytest.mark.parametrize("module", sorted(MODULES))
def test_imports_respect_the_layers(module):
    mine = part(module)
    assert mine in LAYERS, f"{module} belongs to no layer of LAYERS ({mine!r})"
    bad = []
    for src, _, line in imports(module):
        theirs = part(src)
        if theirs != mine and theirs not in LAYERS[mine] and mine != "api":
            bad.append(f"{module}:{line} ({mine}) imports {src} ({theirs})")
    assert not bad, "\n".join(bad)


def test_the_import_graph_has_no_cycle():
    graph = {m: {src for src, _, _ in imports(m) if src in MODULES and src != m} for m in MODULES}
    # a package's __init__ re-exports its modules: an edge module -> its own package is a
    # cycle in name only when the package imports it back, which Python resolves; drop them
    for m, deps in graph.items():
        graph[m] = {d for d in deps if not m.startswith(d + ".")}
    state: dict[str, int] = {}
    path: list[str] = []

    def visit(m: str) -> None:
        state[m] = 1
        path.append(m)
        for d in sorted(graph[m]):
            if state.get(d) == 1:
                cycle = [*path[path.index(d) :], d]
                raise AssertionError("import cycle: " + " -> ".join(cycle))
            if d not in state:
                visit(d)
        path.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m)


#: The seam of the fused path: the only modules that launch kernels or ask whether one runs.
SEAM = "torch_explore.fused"
SEAM_ONLY = {"launch", "runs_fused"}


def test_only_the_seam_launches_kernels():
    """No module outside ``torch_explore.fused`` imports the kernels, ``launch`` or
    ``runs_fused``, nor reaches them as attributes; owners call the typed wrappers."""
    bad = []
    for module in MODULES:
        if module == SEAM or module.startswith(SEAM + "."):
            continue
        for src, name, line in imports(module):
            if src.startswith(SEAM + ".kernels") or (src.startswith(SEAM) and name in SEAM_ONLY):
                bad.append(f"{module}:{line} imports {src}{'.' + name if name else ''}")
        tree = ast.parse(MODULES[module].read_text())
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and node.attr in SEAM_ONLY | {"kernels"}
                    and isinstance(node.value, ast.Name) and node.value.id == "fused"):  # fmt: skip
                bad.append(f"{module}:{node.lineno} reaches fused.{node.attr}")
    assert not bad, "\n".join(bad)


def test_the_kernels_import_nothing_of_the_package_but_themselves():
    bad = [f"{m}:{line} imports {src}" for m in MODULES if m.startswith(SEAM + ".kernels")
           for src, _, line in imports(m) if not src.startswith(SEAM + ".kernels")]  # fmt: skip
    assert not bad, "\n".join(bad)


def test_every_fused_operation_is_called_by_its_owner():
    """Each declared operation's owner module imports its wrapper from the seam, and no
    other module does (one caller per operation: the owner runs the eager reference where
    the wrapper declines)."""
    from torch_explore.fused import OPERATIONS

    users: dict[str, set[str]] = {}
    for module in MODULES:
        if module.startswith(SEAM):
            continue
        for src, name, _ in imports(module):
            if src.startswith(SEAM + ".") and name is not None:
                users.setdefault(f"{src.rsplit('.', 1)[-1]}.{name}", set()).add(module)
    for op in OPERATIONS.values():
        assert users.get(op.name) == {op.owner}, (op.name, users.get(op.name), op.owner)


def test_the_architecture_page_shows_the_registry():
    """docs/ARCHITECTURE.md's table of the seam lists exactly the registered operations, with
    their kernels, references, owners and agreement."""
    import re

    from torch_explore.fused import OPERATIONS

    page = (PACKAGE.parent / "docs" / "ARCHITECTURE.md").read_text()
    rows = re.findall(r"^\| `([a-z_]+\.[A-Za-z_]+)` \| (.+?) \| `(.+?)` \| `(.+?)` \| (.+?) \|$",
                      page, re.M)  # fmt: skip
    shown = {name: (tuple(re.findall(r"`(\w+)`", ks)), ref, owner, agree)
             for name, ks, ref, owner, agree in rows}  # fmt: skip
    want = {op.name: (op.kernels, op.reference, op.owner,
                      "bit for bit" if op.exact else "to rounding")
            for op in OPERATIONS.values()}  # fmt: skip
    assert shown == want
