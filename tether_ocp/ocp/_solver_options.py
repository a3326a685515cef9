"""The user's extra solver options (``OCPOptions.ipopt_options`` / ``fatrop_options``) checked before the OCP is built.

In: the options. Out: nothing, or a :class:`~tether_ocp.errors.ParameterError` naming the option Ipopt (or
fatrop) refuses: an unknown name, a value of the wrong type, a value out of range, or one refused only at
solve time (Ipopt's "Invalid_Option" status, e.g. a linear solver this Ipopt lacks). How: the solver is
built and run once on a one-variable toy NLP (min x², x = 1) with the options, which takes milliseconds;
on failure each option is tried alone to name the culprit. Ipopt prints its help text for a refused value
to the C-level stdout, which is captured for the message. Nothing of this touches the OCP's own solver,
so valid options give exactly the same solution; with no extra options nothing is run at all.
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile

import casadi as ca

from ..errors import ParameterError

__all__: list[str] = []  # private; entry point: check_solver_options


@contextlib.contextmanager
def _captured_stdout(out: list[str]):
    """Collect what C code writes to file descriptor 1 (Ipopt's journalist) into `out`."""
    sys.stdout.flush()
    try:
        fd = sys.stdout.fileno() if hasattr(sys.stdout, "fileno") else 1
    except (OSError, ValueError):  # pytest's capture, notebooks: the C-level stdout is fd 1 anyway
        fd = 1
    saved = os.dup(fd)
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        os.dup2(tmp.fileno(), fd)
        try:
            yield
        finally:
            os.dup2(saved, fd)
            os.close(saved)
            tmp.seek(0)
            out.append(tmp.read().decode(errors="replace"))


def _try(solver: str, options: dict) -> str:
    """'' if the toy NLP builds and runs with `options`, else why not (the solver's own words)."""
    x = ca.SX.sym("x")
    nlp = {"x": x, "f": x ** 2, "g": x - 1}
    if solver == "fatrop":
        sopts = {"fatrop": {"print_level": 0, **options}, "structure_detection": "auto", "equality": [True]}
    else:
        sopts = {"ipopt.print_level": 0, "ipopt.sb": "yes", **{f"ipopt.{k}": v for k, v in options.items()}}
    printed: list[str] = []
    try:
        with _captured_stdout(printed):
            f = ca.nlpsol("tether_ocp_option_check", solver, nlp, {**sopts, "print_time": False, "error_on_fail": False})
            f(x0=0.0, lbg=0.0, ubg=0.0)
    except RuntimeError as err:
        lines = [ln.strip() for ln in (printed[0] if printed else "").splitlines() if ln.strip().startswith("Setting:")]
        last = str(err).strip().splitlines()[-1].split(": ", 1)[-1] if str(err).strip() else "refused"
        return (lines[0] if lines else last).rstrip(".")
    if solver == "ipopt" and f.stats().get("return_status") == "Invalid_Option":
        return "Ipopt returned status 'Invalid_Option' (a value it accepts by type but cannot use, e.g. an unavailable linear solver)"
    return ""


def check_solver_options(solver: str, options: dict) -> None:
    """Raise :class:`ParameterError` naming each option of `options` that `solver` ("ipopt" or "fatrop") refuses.

    Parameters
    ----------
    solver : {"ipopt", "fatrop"}
        The solver the options are for.
    options : dict
        Option names (without the "ipopt." prefix) and values.
    """
    field = f"spec.{solver}_options"
    for k in options:
        if not isinstance(k, str):
            raise ParameterError(f"`{field}` keys must be option names (str); got {k!r}.")
    if not options or not _try(solver, options):
        return
    bad = [(k, why) for k, v in options.items() if (why := _try(solver, {k: v}))]
    if not bad:  # each alone is fine; together they are not
        bad = [(", ".join(options), _try(solver, options))]
    detail = "; ".join(f"{k!r} = {options.get(k, '...')!r}: {why}" for k, why in bad)
    raise ParameterError(f"`{field}` holds an option {solver} refuses (unknown name, wrong type or invalid value): {detail}.")
