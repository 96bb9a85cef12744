"""rotorid: Kalman-based identification of the loads on a rotating helicopter blade.

``rotorid.load(workdir)`` reads a run's artefacts as labelled data and
``rotorid.api.run(config, workdir, stages=...)`` runs stages from Python
(:mod:`rotorid.api`); the command line is ``rotorid`` (:mod:`rotorid.cli`).
"""

from typing import Any

__version__ = "0.1.0"


def __getattr__(name: str) -> Any:
    # Lazy: ``import rotorid`` stays light; ``rotorid.load`` / ``rotorid.api`` import on use.
    if name in ("load", "run", "Results"):
        from rotorid import api

        return getattr(api, name)
    if name == "api":
        import importlib

        return importlib.import_module("rotorid.api")
    raise AttributeError(f"module 'rotorid' has no attribute {name!r}")
