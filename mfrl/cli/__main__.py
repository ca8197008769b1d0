"""``python -m mfrl.cli``: the ``mfrl`` command."""

from mfrl.cli import main

main()
