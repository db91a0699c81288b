"""``python -m rlscape``: the ``rlscape`` command (rlscape.cli)."""

from .cli import main

main()
