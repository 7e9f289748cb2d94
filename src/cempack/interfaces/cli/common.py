"""What every command shares: the typer app, the consoles, the common options, tables, JSON
output, progress bars and the one-sentence failure."""

from __future__ import annotations

import json
import sys
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from ..._defaults import K_MAX
from ...errors import CempackError
from ...limits import check_output_dir

app = typer.Typer(
    name="cempack",
    help="Packing density, paste design and PC spacing for concrete mixes with less cement.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    # help texts are plain text: "[pack]" is a TOML table, not rich markup to be eaten
    rich_markup_mode="markdown",
)


console = Console()


if not console.is_terminal:  # logs and make run: wide enough for the paper's table
    console.width = 160


err_console = Console(stderr=True)


JsonOpt = Annotated[bool, typer.Option("--json", help="Print a JSON result on stdout.")]


ThreadsOpt = Annotated[
    int | None,
    typer.Option(
        min=1,
        help=(
            "Threads for the placement (default: NUMBA_NUM_THREADS or all cores, less "
            "those other processes keep busy)."
        ),
    ),
]


#: PC neighbours per PC particle, bounded as a config's ``[spacing] k`` is.
KOpt = Annotated[int, typer.Option(min=1, max=K_MAX, help="PC neighbours per PC particle.")]


SeedOpt = Annotated[
    int | None,
    typer.Option(min=0, max=2**63 - 1, help="Seed, 0 to 2**63 - 1 (overrides the file's)."),
]


MemoryOpt = Annotated[
    float | None,
    typer.Option(
        "--max-memory",
        min=0.001,
        help="Memory budget in GB (default: CEMPACK_MAX_MEMORY_GB, else 80 percent of the "
        "memory available).",
    ),
]


def _version(value: bool) -> None:
    if value:
        from ..._version import __version__

        typer.echo(f"cempack {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool,
        typer.Option("--version", callback=_version, is_eager=True, help="Print the version."),
    ] = False,
) -> None:
    """cempack: packing densities, pastes, particle packings and PC spacing of cement mixes."""


def use_agg() -> None:
    """Figures from the command line go to files: the Agg backend (the library never chooses
    one, so that notebooks keep theirs)."""
    import matplotlib

    matplotlib.use("Agg")


def emit_json(data: Any) -> None:
    from ...io import to_json

    sys.stdout.write(to_json(data) + "\n")


CsvOpt = Annotated[
    Path | None, typer.Option("--csv", help="Also write the table as CSV to this file.")
]


def table(
    title: str,
    columns: list[str],
    rows: list[list[Any]],
    csv: Path | None = None,
    show: bool = True,
) -> None:
    """A rich table; every text is escaped, so that ``[µm]`` is shown, not taken as markup.
    ``csv``: also written there (to a temporary name, then renamed into place)."""
    if csv is not None:
        import csv as _csv
        import io

        from ...io import write_text

        check_output_dir(csv.parent)
        buf = io.StringIO()
        w = _csv.writer(buf)
        w.writerow(columns)
        for r in rows:
            w.writerow([f"{v:.6g}" if isinstance(v, float) else v for v in r])
        write_text(csv, buf.getvalue())
    if not show:
        return
    t = Table(title=escape(title))
    for i, c in enumerate(columns):
        text = c in ("material", "mix", "quantity", "constituent", "role")
        # names are never cut ("M_C..." in an 80-column terminal): the numbers give way
        widest = max((len(str(r[i])) for r in rows if i < len(r)), default=0)
        t.add_column(
            escape(c),
            justify="left" if text else "right",
            min_width=widest if text else None,
            overflow="fold",  # a number too wide for its column wraps, it is never cut
        )
    for r in rows:
        t.add_row(*[escape(f"{v:.4g}" if isinstance(v, float) else str(v)) for v in r])
    console.print(t)


def save_plot(ax: Any, plot: Path) -> Path:
    """Save a figure where ``--plot`` says (``.png`` added to a name without a suffix) and
    return the path written."""
    from ..plots import save_figure

    if plot.is_dir():
        raise CempackError(f"--plot {str(plot)!r} is a folder; give an image file name (.png)")
    if not plot.suffix:
        plot = plot.with_name(plot.name + ".png")
    if plot.suffix.lower() not in (".png", ".svg", ".pdf"):
        raise CempackError(f"--plot {str(plot)!r}: the image must be .png, .svg or .pdf")
    check_output_dir(plot.parent)
    return save_figure(ax, plot)


@contextmanager
def progress_bar(label: str, enabled: bool, unit: str = "particles"):
    """A rich progress bar with ETA; yields a callback(n_done, n_total) or None.

    The callback also has ``.dense(fraction, max_overlap)``, which the dense packing calls
    with the solid fraction of its best overlap-free state and the largest overlap.
    """
    if not enabled:
        yield None
        return
    if not err_console.is_terminal:  # a log or a pipe (make run): a line now and then
        yield _ProgressLines(label, unit)
        return
    from rich.progress import (
        BarColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    with Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        TextColumn("{task.completed}/{task.total} " + unit),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=err_console,
        transient=True,
    ) as bar:
        task = bar.add_task(label, total=1)

        class _Callback:
            def __call__(self, done: int, total: int) -> None:
                bar.update(task, completed=done, total=total)

            def dense(self, fraction: float, max_overlap: float) -> None:
                bar.update(
                    task,
                    description=f"dense packing: solid fraction {fraction:.4f}, "
                    f"largest overlap {max_overlap:.1e} of contact",
                )

        yield _Callback()


#: Seconds between two progress lines written to a log or a pipe.
PROGRESS_LINE_S = 10.0


class _ProgressLines:
    """The progress callback of :func:`progress_bar` on a non-terminal: a plain line at most
    every :data:`PROGRESS_LINE_S` seconds, with the share done, and one at the end."""

    def __init__(self, label: str, unit: str) -> None:
        import time

        self.label, self.unit, self.clock = label, unit, time.monotonic
        self.last = self.clock()  # the first line after PROGRESS_LINE_S, or at the end

    def _line(self, text: str, force: bool = False) -> None:
        now = self.clock()
        if force or now - self.last >= PROGRESS_LINE_S:
            self.last = now
            err_console.print(f"{self.label}: {text}", highlight=False, soft_wrap=True)

    def __call__(self, done: int, total: int) -> None:
        share = 100.0 * done / total if total else 0.0
        self._line(f"{done:,} of {total:,} {self.unit} ({share:.0f} %)", force=done >= total > 0)

    def dense(self, fraction: float, max_overlap: float) -> None:
        self._line(
            f"dense packing: solid fraction {fraction:.4f}, largest overlap "
            f"{max_overlap:.1e} of contact"
        )


def status_lines(text: str, enabled: bool):
    """A spinner with a changing text on a terminal, plain lines in a log or a pipe; yields
    ``note(text)`` (or a no-op when not ``enabled``)."""
    from contextlib import contextmanager

    @contextmanager
    def ctx():
        if not enabled:
            yield lambda _text: None
        elif err_console.is_terminal:
            with err_console.status(text, spinner="dots") as st:
                yield lambda t: st.update(t)
        else:
            err_console.print(text, highlight=False)
            yield lambda t: err_console.print(t, highlight=False, soft_wrap=True)

    return ctx()


def warn(summary: dict) -> None:
    """The summary's warnings, one per line, on stderr."""
    for w in summary.get("warnings", []):
        err_console.print(f"[yellow]warning:[/yellow] {escape(w)}", soft_wrap=True)


def print_estimate(mix: Any, opts: Any, max_memory: float | None) -> None:
    """Before a packing: particles per material, memory and a rough time (refused above the
    memory budget before anything is printed)."""
    from ...simulation.pack_label_measure import estimate

    e = estimate(mix, opts, max_memory)
    per = ", ".join(f"{name} {c:,.0f}" for name, c in e["per_material"].items())
    err_console.print(
        f"about {e['n_particles']:,.0f} particles ({escape(per)}), {e['bytes'] / 1e9:.2g} GB of "
        f"memory, roughly {e['seconds']:.0f} s at {e['rate']:,.0f} particles per second on 2 "
        "cores (longer near jamming)",
        highlight=False,
        soft_wrap=True,
    )


def how_packed(stats: dict) -> str:
    """One phrase on how the placement went (random placement or dense algorithm)."""
    alg = stats.get("algorithm", "rsa")
    if "attempts_per_sphere" in stats:
        return f"{alg}, {stats['attempts_per_sphere']:.1f} attempts per particle"
    return (
        f"{alg}: {stats['placed_by_random_placement']:,} by random placement, "
        f"{stats['placed_by_dense']:,} by the dense algorithm ({stats['steps']:,} FIRE steps)"
    )


def fail(message: str) -> None:
    """One line on stderr (or a JSON object on stdout under ``--json``), exit code 2."""
    if "--json" in sys.argv[1:]:
        sys.stdout.write(json.dumps({"error": message}) + "\n")
    else:
        err_console.print(f"[red]error:[/red] {escape(message)}", highlight=False, soft_wrap=True)
    sys.exit(2)
