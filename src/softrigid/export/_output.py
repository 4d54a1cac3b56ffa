"""Output folders and files of the exports: a folder that cannot be made or a file that
cannot be written is an :class:`~softrigid.errors.OutputError` naming the path."""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path
from typing import Iterator, Union

from ..errors import OutputError


def _reason(err: OSError) -> str:
    return err.strerror or str(err) or type(err).__name__


def output_dir(path: Union[str, Path]) -> Path:
    """``path`` as a folder, made with its parents if needed."""
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise OutputError(out, "is a file, not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        where = f" ({err.filename})" if err.filename and str(err.filename) != str(out) else ""
        raise OutputError(out, f"the folder cannot be made: {_reason(err)}{where}") from None
    return out


@contextmanager
def writing(path: Union[str, Path]) -> Iterator[Path]:
    """Run a write of ``path``; an ``OSError`` becomes an :class:`OutputError` naming it."""
    try:
        yield Path(path)
    except OutputError:
        raise
    except OSError as err:
        raise OutputError(path, _reason(err)) from None
