"""The type stubs describe the native module as it is, and ship with the package."""

from __future__ import annotations

import ast
import inspect
from pathlib import Path

import piste
from piste import _native

PKG = Path(piste.__file__).parent


def stub_names() -> tuple[set[str], dict[str, set[str]]]:
    tree = ast.parse((PKG / "_native.pyi").read_text())
    top: set[str] = set()
    members: dict[str, set[str]] = {}
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            top.add(node.name)
            members[node.name] = {
                n.name for n in node.body if isinstance(n, ast.FunctionDef) and not n.name.startswith("__")
            }
        elif isinstance(node, ast.FunctionDef):
            top.add(node.name)
        elif (
            isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) and not node.target.id.startswith("_")
        ):
            top.add(node.target.id)
    return top, members


def test_every_native_name_has_a_stub_and_no_stub_is_stale() -> None:
    top, members = stub_names()
    assert top == {n for n in dir(_native) if not n.startswith("_")}
    for cls in (_native.Engine, _native.Arena):
        assert members[cls.__name__] == {n for n, _ in inspect.getmembers(cls) if not n.startswith("_")}, cls


def test_py_typed_ships() -> None:
    assert (PKG / "py.typed").is_file()
