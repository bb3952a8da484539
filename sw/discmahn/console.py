"""Terminal output for every command and bench: rich tables on stdout, progress bars on stderr."""
from __future__ import annotations

from contextlib import contextmanager
from typing import Iterator, Sequence

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table


def print_table(title: str, header: Sequence[str], rows: Sequence[Sequence[object]], caption: str | None = None,
                width: int | None = None) -> None:
    """One table on stdout, columns right-aligned."""
    table = Table(title=title, caption=caption)
    for h in header:
        table.add_column(str(h), justify="right")
    for row in rows:
        table.add_row(*(str(v) for v in row))
    Console(width=width).print(table)


@contextmanager
def progress_bar(enabled: bool = True) -> Iterator[Progress | None]:
    """A rich progress bar on stderr (so --json stdout stays clean), or None when disabled."""
    if not enabled:
        yield None
        return
    bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                   console=Console(stderr=True))
    with bar:
        yield bar
