"""``python -m cempack`` runs the command line."""

from .cli import main

main()
