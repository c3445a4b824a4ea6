"""Where the repository is: the one definition of :data:`REPO_ROOT` that every layer imports (results, figures,
notebooks, the build folder and the site are all found from it)."""

from __future__ import annotations

from pathlib import Path

__all__ = ["PACKAGE_ROOT", "REPO_ROOT"]

PACKAGE_ROOT = Path(__file__).resolve().parent
"""The folder of the package ``famula_lib``."""
REPO_ROOT = PACKAGE_ROOT.parent
"""The repository's root: the folder that holds ``famula_lib/``, ``results/``, ``notebooks/`` and ``build/``."""
