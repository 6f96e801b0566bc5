"""``python -m sins_cli.cli``: the same as the ``sins`` command."""

from sins_cli.cli import main

main()
