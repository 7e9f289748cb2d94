"""``python -m cempack`` runs the command line."""

from .interfaces.cli import main

main()
