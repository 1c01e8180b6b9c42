"""The package layers, read from every module's imports (module level and inside functions).

nurbs < core < reconstruction | refinement < render | io | animation < pipeline < cli | ui (animation
uses render and reconstruction, never io or refinement, and nothing below imports it): a package may
import only those it is allowed below, so the two halves of the pipeline never import each other.
"""
import ast
from pathlib import Path

import toonstudio

ALLOWED = {
    "nurbs": set(),
    "core": {"nurbs"},
    "reconstruction": {"core", "nurbs"},
    "refinement": {"core", "nurbs"},
    "render": {"core", "nurbs"},
    "io": {"reconstruction", "refinement", "core", "nurbs"},
    "animation": {"reconstruction", "render", "core", "nurbs"},
}
ROOT = Path(toonstudio.__file__).parent


def _imported_packages(path: Path) -> set[str]:
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                 else [node.module or ""] if isinstance(node, ast.ImportFrom) and node.level == 0 else [])
        found |= {n.split(".")[1] for n in names if n.startswith("toonstudio.") and n.count(".") >= 1}
    return found


def test_every_package_imports_only_the_layers_below_it():
    wrong = []
    for package, allowed in ALLOWED.items():
        files = sorted((ROOT / package).glob("*.py"))
        assert files, package
        for path in files:
            extra = _imported_packages(path) - allowed - {package}
            if extra:
                wrong.append(f"{path.relative_to(ROOT)} imports {sorted(extra)}")
    assert not wrong, wrong


def test_the_checker_sees_a_forbidden_import(tmp_path):
    module = tmp_path / "m.py"
    module.write_text("def f():\n    from toonstudio.refinement.apply import apply_strokes\n")
    assert _imported_packages(module) == {"refinement"}
