"""The command line ``tether-ocp`` (also ``python -m tether_ocp``): list the studies, run one, show versions.

In: the arguments of ``tether-ocp list``, ``tether-ocp run STUDY [--quick] [ARGS ...]`` or
``tether-ocp info``. Out: text on standard output and an exit code. ``list`` reads the module
docstrings of ``problems/*.py`` (the question and what each reproduces) without importing them;
``run`` starts ``problems/STUDY.py`` in a subprocess with the same interpreter, passing the other
arguments through (the results go where the study writes them: ``results/STUDY/`` or
``$TETHER_OCP_RESULTS/STUDY/``); ``info`` prints the versions of tether_ocp, its dependencies and
Python, and the parameter presets.

The studies live in the source checkout's ``problems/`` folder beside the package; a wheel install
has none (``$TETHER_OCP_PROBLEMS`` may name the folder instead).
"""

from __future__ import annotations

import argparse
import ast
import os
import platform
import re
import subprocess
import sys
from importlib import metadata
from pathlib import Path

from ._version import __version__
from .errors import ParameterError
from .params import paper_1994, paper_1994_calibrated

__all__ = ["main", "problems_dir", "list_studies"]

#: The packages whose versions ``info`` prints (distribution names).
VERSIONED = ("casadi", "numpy", "scipy", "osqp", "matplotlib", "control", "pandas")


def problems_dir() -> Path:
    """The folder of the study scripts: ``$TETHER_OCP_PROBLEMS``, else ``problems/`` of the source checkout.

    Returns
    -------
    Path

    Raises
    ------
    FileNotFoundError
        There is no such folder (e.g. tether_ocp installed from a wheel): the message says where it
        looked and how to get the studies.
    """
    root = os.environ.get("TETHER_OCP_PROBLEMS")
    path = Path(root) if root else Path(__file__).resolve().parents[1] / "problems"
    if not path.is_dir():
        raise FileNotFoundError(
            f"no studies folder at {path}: the studies are the scripts in problems/ of the tether_ocp source checkout, "
            "which this installation does not include. Clone the repository and `pip install -e .` there, or set "
            "TETHER_OCP_PROBLEMS to the problems/ folder."
        )
    return path


def list_studies(folder: Path | None = None) -> dict[str, tuple[str, str]]:
    """Each study's name with its title and what it reproduces, from its module docstring.

    Parameters
    ----------
    folder : Path, optional
        The studies folder (dimensionless path); :func:`problems_dir` by default.

    Returns
    -------
    dict of str -> (str, str)
        ``name -> (title, reproduces)``: the docstring's first line and its ``Reproduces:``
        paragraph up to "Writes" (empty if it has none).

    Raises
    ------
    FileNotFoundError
        `folder` is not a folder.
    """
    folder = problems_dir() if folder is None else Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"`folder` must be a folder of study scripts; {str(folder)!r} is not a folder.")
    out = {}
    for path in sorted(folder.glob("*.py")):
        if path.name.startswith("_"):
            continue
        doc = ast.get_docstring(ast.parse(path.read_text(encoding="utf-8"))) or ""
        title = doc.strip().splitlines()[0] if doc.strip() else "(no docstring)"
        reproduces = ""
        for para in doc.split("\n\n"):
            if para.strip().startswith("Reproduces:"):
                reproduces = " ".join(para.split()).removeprefix("Reproduces:").split(" Writes ")[0].strip()
        out[path.stem] = (title, reproduces)
    return out


def _versions() -> dict[str, str]:
    found = {"tether_ocp": __version__, "python": f"{platform.python_version()} ({sys.executable})"}
    for name in VERSIONED:
        try:
            found[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            found[name] = "not installed" + (" (optional)" if name in ("control", "pandas") else "")
    return found


def _cmd_list(_args) -> int:
    studies = list_studies()
    width = max(map(len, studies), default=0)
    for name, (title, reproduces) in studies.items():
        print(f"{name:<{width}}  {title}")
        if reproduces:
            print(f"{'':<{width}}  reproduces: {reproduces}")
    print(f"\nrun one with: tether-ocp run STUDY [--quick]   (studies in {problems_dir()})")
    return 0


def _cmd_run(args) -> int:
    studies = list_studies()
    if args.study not in studies:
        raise ParameterError(f"`STUDY` must be one of {', '.join(studies)}; got {args.study!r} (see `tether-ocp list`).")
    script = problems_dir() / f"{args.study}.py"
    cmd = [sys.executable, str(script), *(["--quick"] if args.quick else []), *args.rest]
    return subprocess.call(cmd)


def _cmd_info(_args) -> int:
    for name, version in _versions().items():
        print(f"{name:<11} {version}")
    print("presets:")
    for factory in (paper_1994, paper_1994_calibrated):
        doc = re.sub(r":\w+:`~?([^`]*)`", r"\1", (factory.__doc__ or "").strip().splitlines()[0])
        print(f"  {factory.__name__}()  {factory().name!r}: {doc}")
    try:
        print(f"studies: {problems_dir()}")
    except FileNotFoundError:
        print("studies: none (not a source checkout; see `tether-ocp list`)")
    return 0


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="tether-ocp", description="Optimal control of tethered flight vehicles "
                                     "(No & Cochran, JGCD 1994): the studies and the installation.")
    parser.add_argument("--version", action="version", version=f"tether_ocp {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="{list,run,info}")
    sub.add_parser("list", help="the studies in problems/ and what each reproduces").set_defaults(func=_cmd_list)
    run = sub.add_parser("run", help="run problems/STUDY.py (extra arguments are passed to it)")
    run.add_argument("study", metavar="STUDY", help="a name from `tether-ocp list`")
    run.add_argument("--quick", action="store_true", help="the quick configuration (results/STUDY-quick/)")
    run.add_argument("rest", nargs=argparse.REMAINDER, help="further arguments for the study script")
    run.set_defaults(func=_cmd_run)
    sub.add_parser("info", help="versions of tether_ocp, its dependencies and Python; the presets").set_defaults(func=_cmd_info)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code (that of the study for ``run``).

    Parameters
    ----------
    argv : list of str, optional
        The arguments after the program name (dimensionless strings); ``sys.argv[1:]`` by default.

    Returns
    -------
    int
        0 on success, 2 for a usage error (unknown study, no studies folder), else the study's code.
    """
    args = _parser().parse_args(sys.argv[1:] if argv is None else argv)
    try:
        return args.func(args)
    except (ParameterError, FileNotFoundError) as exc:
        print(f"tether-ocp {args.command}: error: {exc}", file=sys.stderr)
        return 2
