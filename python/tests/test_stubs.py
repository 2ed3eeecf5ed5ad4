"""The type stubs of the extension (orient/_orient.pyi) name exactly the members the classes have.

The stubs share blocks through stub-only base classes (names starting with "_"); a member is
counted for a class when the class or one of its stub bases declares it.
"""

import ast
from pathlib import Path

import pytest

import orient
from orient import _orient

STUB = Path(orient.__file__).resolve().parent / "_orient.pyi"
CLASSES = ["Ekf21", "Paper21", "Madgwick", "Mahony", "Ekf21State"]


def _stub_classes():
    tree = ast.parse(STUB.read_text(encoding="utf-8"))
    out = {}
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            names = set()
            for item in node.body:
                if isinstance(item, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    names.add(item.name)
                elif isinstance(item, ast.AnnAssign) and isinstance(item.target, ast.Name):
                    names.add(item.target.id)
            bases = [b.id for b in node.bases if isinstance(b, ast.Name)]
            out[node.name] = (names, bases)
    return out


def _members(classes, name):
    names, bases = classes[name]
    result = set(names)
    for b in bases:
        if b in classes:
            result |= _members(classes, b)
    return result


@pytest.mark.parametrize("name", CLASSES)
def test_stub_members_match_the_extension(name):
    classes = _stub_classes()
    assert name in classes, f"{name} missing from {STUB.name}"
    stub = {m for m in _members(classes, name) if not m.startswith("_")}
    runtime = {m for m in dir(getattr(_orient, name)) if not m.startswith("_")}
    assert stub == runtime, (
        f"{name}: only in the stub {sorted(stub - runtime)}, only in the extension {sorted(runtime - stub)}"
    )


def test_stub_only_bases_are_not_extension_classes():
    for name, (_, bases) in _stub_classes().items():
        for b in bases:
            if b.startswith("_"):
                assert not hasattr(_orient, b), f"{b} (base of {name}) is a stub-only name"
