"""The package version (one place; read by ``tether_ocp.__version__`` and the provenance of results)."""

__all__ = ["__version__"]

__version__ = "0.1.0"
