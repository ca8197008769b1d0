"""Where the scenes and vehicle models shipped with mfrl live.

The repository keeps them at its top level (``scenes/``, ``models/``); a built wheel carries
copies inside the package (``mfrl/_data/``, written by ``setup.py``'s build step), so an install
outside the checkout (a Ray worker, a user's venv) finds them too.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["data_dir"]

_PACKAGE = Path(__file__).resolve().parent


def data_dir(kind: str) -> Path:
    """The folder of shipped ``kind`` files (``"scenes"`` or ``"models"``)."""
    packaged = _PACKAGE / "_data" / kind
    return packaged if packaged.is_dir() else _PACKAGE.parent / kind
