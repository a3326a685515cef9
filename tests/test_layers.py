"""Import layers (house style): parameters import no CasADi, only plotting imports matplotlib,
only the study helper writes files."""

import ast
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / "tether_ocp"


def _imports(path: Path, top_level_only: bool) -> set[str]:
    tree = ast.parse(path.read_text())
    nodes = tree.body if top_level_only else list(ast.walk(tree))
    out = set()
    for node in nodes:
        if isinstance(node, ast.Import):
            out |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module.split(".")[0])
    return out


def test_parameters_and_errors_import_no_casadi_at_import_time():
    for name in ("params.py", "errors.py", "_checks.py", "atmosphere.py", "perturbations.py"):
        assert "casadi" not in _imports(PKG / name, top_level_only=True), name


def test_only_plotting_imports_matplotlib():
    users = {p.name for p in PKG.glob("*.py") if "matplotlib" in _imports(p, top_level_only=False)}
    assert users == {"plotting.py"}


def test_only_the_study_helper_writes_files():
    writers = {p.name for p in PKG.glob("*.py") if any(k in p.read_text() for k in (".write_text(", ".write_bytes(", "os.replace("))}
    assert writers <= {"studies.py"}
