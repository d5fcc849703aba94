"""``python -m gaitlab`` is the ``gaitlab`` command."""

from gaitlab.cli import main

main()
