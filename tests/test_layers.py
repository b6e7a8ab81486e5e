"""The Python package in layers: every module of `piste` belongs to one layer (docs/architecture.md), imports
only from its own layer or a lower one, and no modules import each other in a circle. Imports inside
functions count (they run as surely as the others, only later); an import under `if TYPE_CHECKING:`
does not (it never runs: annotations only). Read from the source, so nothing is imported here."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "bindings" / "python"

#: The layers from the bottom up; a module is in the layer of the longest prefix naming it.
LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    (
        "base",
        (
            "piste._native",
            "piste.errors",
            "piste.limits",
            "piste.extras",
            "piste.shipped",
            "piste.files",
            "piste.seeds",
            "piste.run_folder",
            "piste.actor_file",
            "piste.model_file",
            "piste.words",
            "piste.training.algorithms",
        ),
    ),
    ("dac", ("piste.dac",)),
    ("players, envs", ("piste.arguments", "piste.players", "piste.envs")),
    ("media", ("piste.media",)),
    ("evaluation", ("piste.evaluation",)),
    ("report", ("piste.report",)),
    ("training", ("piste.training",)),
    ("distributed", ("piste.distributed",)),
    ("cli", ("piste.cli", "piste.serve")),
    # piste/__init__.py: the public names, which load from every layer below.
    ("the package", ("piste",)),
)


def modules(root: Path) -> dict[str, Path]:
    """Every module of the package under `root` by dotted name (a package by its own name)."""
    out = {}
    for f in sorted((root / "piste").rglob("*.py")):
        parts = list(f.relative_to(root).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = f
    # The extension: compiled, it imports nothing of the package.
    out.setdefault("piste._native", root / "piste" / "_native.pyi")
    return out


def _type_checking_only(tree: ast.AST) -> set[int]:
    """The ids of the nodes under `if TYPE_CHECKING:` (its body, not its else)."""
    skipped = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and ast.unparse(node.test).endswith("TYPE_CHECKING"):
            for child in node.body:
                skipped |= {id(n) for n in ast.walk(child)}
    return skipped


def imports(name: str, path: Path, known: dict[str, Path]) -> list[tuple[str, int]]:
    """The modules of the package that module `name` imports, with the line of each import."""
    if path.suffix == ".pyi":
        return []
    tree = ast.parse(path.read_text(), str(path))
    skipped = _type_checking_only(tree)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = []
    for node in ast.walk(tree):
        if id(node) in skipped:
            continue
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module or ""
            # `from piste.training import metrics` imports the module metrics; `from piste.errors import X`
            # the module piste.errors.
            targets = [f"{source}.{a.name}" if f"{source}.{a.name}" in known else source for a in node.names]
        else:
            continue
        resolved = set()
        for t in targets:
            while t and t not in known:
                t = t.rpartition(".")[0]
            resolved.add(t)
        found += [(t, node.lineno) for t in sorted(resolved) if t and t != name]
    return found


def layer_of(name: str) -> int | None:
    best: tuple[int, int] | None = None
    for index, (_, prefixes) in enumerate(LAYERS):
        for p in prefixes:
            if (name == p or name.startswith(p + ".")) and (best is None or len(p) > best[1]):
                best = (index, len(p))
    return None if best is None else best[0]


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(out)


def findings(root: Path) -> tuple[list[str], list[list[str]], list[str]]:
    """(modules in no layer, import circles, upward imports as `a:LINE -> b (layer -> layer)`)."""
    known = modules(root)
    graph: dict[str, set[str]] = {m: set() for m in known}
    upward = []
    for m, path in known.items():
        for target, line in imports(m, path, known):
            graph[m].add(target)
            lm, lt = layer_of(m), layer_of(target)
            if lm is not None and lt is not None and lt > lm:
                upward.append(f"{m}:{line} -> {target} ({LAYERS[lm][0]} -> {LAYERS[lt][0]})")
    unplaced = sorted(m for m in known if layer_of(m) is None)
    return unplaced, circles(graph), upward


def test_every_module_has_a_layer() -> None:
    unplaced, _, _ = findings(PACKAGE)
    assert len(modules(PACKAGE)) > 50, "the listing found the package's modules"
    assert not unplaced, f"modules in no layer (add each to LAYERS, where it belongs): {unplaced}"


def test_no_import_circles() -> None:
    _, found, _ = findings(PACKAGE)
    assert not found, f"{len(found)} import circles (inside functions too): {found}"


def test_no_import_from_a_lower_layer_up_to_a_higher_one() -> None:
    _, _, found = findings(PACKAGE)
    assert not found, f"{len(found)} imports from a lower layer up to a higher one:\n" + "\n".join(found)


def test_the_checks_find_a_circle_an_upward_import_and_skip_type_only_ones(tmp_path: Path) -> None:
    pkg = tmp_path / "piste"
    (pkg / "envs").mkdir(parents=True)
    (pkg / "training").mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "errors.py").write_text("")
    (pkg / "envs" / "__init__.py").write_text("")
    (pkg / "training" / "__init__.py").write_text("")
    # envs.single imports training.runner inside a function (upward, and a circle with it); the runner
    # imports envs.single at the top; envs.vector names training.plan for annotations only.
    (pkg / "envs" / "single.py").write_text("def make():\n    from piste.training import runner\n")
    (pkg / "envs" / "vector.py").write_text(
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from piste.training.plan import StagePlan\n"
    )
    (pkg / "training" / "runner.py").write_text("from piste.envs.single import make\nfrom .plan import StagePlan\n")
    (pkg / "training" / "plan.py").write_text("from piste.errors import X\n")
    unplaced, found, upward = findings(tmp_path)
    assert unplaced == []
    assert found == [["piste.envs.single", "piste.training.runner"]]
    assert upward == ["piste.envs.single:2 -> piste.training.runner (players, envs -> training)"]
