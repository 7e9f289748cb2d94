"""The ``cempack`` command line (typer): a thin layer over the library.

Every subcommand takes ``--json`` to print a machine-readable result on stdout; bad input
ends with one sentence on stderr and exit code 2, never a traceback. One module per group of
commands (:mod:`.materials`, :mod:`.design`, :mod:`.simulate`, :mod:`.study`), what they share
in :mod:`.common`; the logic is the library's.
"""

from __future__ import annotations

import sys

import typer

from ...errors import CempackError
from . import design, materials, simulate, study  # noqa: F401 - each registers its commands
from .common import app, err_console, fail

__all__ = ["app", "main"]


def main() -> None:
    """Entry point: run the app, turning cempack errors into one line and exit code 2."""
    # the usage error class of the click typer runs on (typer may vendor its own click)
    usage_error = next(c for c in typer.BadParameter.__mro__ if c.__name__ == "UsageError")
    try:
        if "--json" in sys.argv[1:]:  # usage errors too as JSON on stdout
            try:
                rv = app(standalone_mode=False)
            except usage_error as exc:
                fail(exc.format_message())
            except typer.Abort:
                raise KeyboardInterrupt from None
            if isinstance(rv, int) and rv:
                sys.exit(rv)
        else:
            app()
    except CempackError as exc:
        fail(str(exc))
    except FileNotFoundError as exc:
        fail(f"no such file: {exc.filename}")
    except OSError as exc:  # a disk that fills up, a folder that vanished under us
        where = f" ({exc.filename})" if exc.filename else ""
        fail(f"{exc.strerror or exc}{where}")
    except KeyboardInterrupt:
        err_console.print("interrupted")
        sys.exit(130)


if __name__ == "__main__":  # pragma: no cover
    main()
