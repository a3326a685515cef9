"""Import layers (house style, ARCHITECTURE.md): values flow one way, so every module imports only from its own
or a lower layer; the numeric core and the result types import no CasADi; only plotting imports matplotlib;
only the study helper writes files. Every import counts, also those inside functions."""

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "tether_ocp"

#: layer of each module (a package counts as one module); see ARCHITECTURE.md
LAYERS = {
    "errors": 0, "_version": 0,
    "validation": 1,
    "atmosphere": 2, "params": 2, "frames": 2, "trajectory": 2, "discretize": 2,
    "dynamics": 3, "_tether_nodes": 3, "model": 3,
    "equilibrium": 4, "linearization": 4, "feedback": 4, "simulation": 4, "_compiled": 4, "_dopri5": 4, "perturbations": 4, "metrics": 4,
    "lqr": 5, "_care": 5, "weights": 5, "finite_horizon": 5, "_riccati_flow": 5, "mpc": 5, "_osqp_qp": 5, "_mpc_qp": 5, "_condensed_qp": 5, "_pbh": 5, "shrinking_mpc": 5, "prestabilised_mpc": 5, "_prestabilised_qp": 5, "ocp": 5, "tvlqr": 5,
    "paper_data": 6, "calibration": 6, "plotting": 6,
    "studies": 7, "sweep": 7, "__init__": 8, "__main__": 8, "cli": 8,
}
NO_CASADI = {"errors", "validation", "params", "_tether_nodes", "trajectory", "discretize", "metrics", "lqr", "_care", "_pbh", "_mpc_qp", "_condensed_qp", "finite_horizon",
             "_riccati_flow", "mpc", "_osqp_qp", "shrinking_mpc", "prestabilised_mpc", "_prestabilised_qp", "plotting", "studies", "paper_data"}


def _modules():
    for path in sorted(PKG.rglob("*.py")):
        rel = path.relative_to(PKG)
        yield (rel.parts[0] if len(rel.parts) > 1 else path.stem), path


def _imports(path: Path) -> tuple[set[str], set[str]]:
    """(external top-level packages, sibling modules of tether_ocp) imported anywhere in the file."""
    tree = ast.parse(path.read_text())
    in_subpackage = path.parent != PKG
    external, internal = set(), set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                (internal if a.name.startswith("tether_ocp.") else external).add(a.name.split(".")[1 if a.name.startswith("tether_ocp.") else 0])
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0 and node.module:
                if node.module.startswith("tether_ocp"):
                    parts = node.module.split(".")
                    internal.update([parts[1]] if len(parts) > 1 else [a.name for a in node.names])
                else:
                    external.add(node.module.split(".")[0])
            elif node.level > 0:
                up = node.level - (1 if in_subpackage else 0)
                if up == 0 and in_subpackage:
                    continue  # inside the subpackage itself
                if node.module:
                    internal.add(node.module.split(".")[0])
                else:
                    internal.update(a.name for a in node.names)
    return external, internal


MODULES = list(_modules())


@pytest.mark.parametrize("name,path", MODULES, ids=[str(p.relative_to(PKG)) for _, p in MODULES])
def test_imports_only_from_lower_or_same_layer(name, path):
    assert name in LAYERS, f"{name} has no layer: add it to LAYERS and to ARCHITECTURE.md"
    _, internal = _imports(path)
    higher = sorted(m for m in internal if LAYERS.get(m, 99) > LAYERS[name])
    assert not higher, f"{path.relative_to(PKG)} (layer {LAYERS[name]}) imports from higher layers: {higher}"


def test_numeric_core_and_result_types_import_no_casadi():
    offenders = sorted(str(p.relative_to(PKG)) for n, p in MODULES if n in NO_CASADI and "casadi" in _imports(p)[0])
    assert not offenders


def test_only_plotting_imports_matplotlib():
    users = {n for n, p in MODULES if "matplotlib" in _imports(p)[0]}
    assert users == {"plotting"}


def test_only_the_study_helper_writes_files():
    writers = {n for n, p in MODULES if any(k in p.read_text() for k in (".write_text(", ".write_bytes(", "os.replace("))}
    assert writers <= {"studies"}


def test_no_import_cycle():
    graph = {}
    for name, path in MODULES:
        graph.setdefault(name, set()).update(m for m in _imports(path)[1] if m in LAYERS and m != name)
    state = {}

    def visit(n, stack):
        state[n] = 1
        for m in graph.get(n, ()):
            if state.get(m) == 1:
                raise AssertionError(f"import cycle: {' -> '.join(stack + [n, m])}")
            if not state.get(m):
                visit(m, stack + [n])
        state[n] = 2

    for n in graph:
        if not state.get(n):
            visit(n, [])
