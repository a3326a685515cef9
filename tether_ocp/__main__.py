"""``python -m tether_ocp``: the command line of :mod:`tether_ocp.cli` (list, run, info)."""

from .cli import main

raise SystemExit(main())
