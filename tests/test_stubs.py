"""The shipped type stubs describe the compiled module, and nothing it lacks."""

import ast
from pathlib import Path

import erg
from erg import _core


def stub_members():
    tree = ast.parse((Path(erg.__file__).parent / "_core.pyi").read_text())
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            yield node.name, [n.name for n in node.body if isinstance(n, ast.FunctionDef)]


def test_stubs_match_the_module():
    classes = dict(stub_members())
    # every class the module has, and no other
    assert set(classes) == {n for n, v in vars(_core).items() if isinstance(v, type) and not n.startswith("_")}
    assert {"Robot", "Scene", "Dsm", "Planner", "NavigationField"} <= set(classes)
    for name, members in classes.items():
        cls = getattr(_core, name)
        for m in members:
            assert hasattr(cls, m), f"{name}.{m} is in the stubs but not in erg._core"
        public = {m for m in dir(cls) if not m.startswith("_")}
        assert public <= set(members), f"{name}: {public - set(members)} missing from the stubs"


def test_py_typed_is_shipped():
    assert (Path(erg.__file__).parent / "py.typed").is_file()
