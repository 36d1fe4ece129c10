"""Shared command-line plumbing: one-line errors for bad input, tracebacks only with --verbose.

Every entry point (``train``, ``tune``, ``sweep``, ``plot``) parses its arguments with
:class:`ArgumentParser` and runs its body through :func:`run_main`: a ``ValueError``,
``TypeError``, ``FileNotFoundError`` or a storage that cannot be reached prints
``prog: error: <one line>`` on stderr and exits with status 2; with ``--verbose`` the
exception propagates with its traceback.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from typing import NoReturn

#: Exit status for bad input (as argparse uses for usage errors).
EXIT_BAD_INPUT = 2
#: Exit status for any other failure.
EXIT_FAILURE = 1


class ArgumentParser(argparse.ArgumentParser):
    """``argparse.ArgumentParser`` whose usage errors are one line (no usage dump)."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see --help)\n")


def one_line(exc: BaseException) -> str:
    """The first non-empty line of an exception's message, prefixed by its type if unclear."""
    text = str(exc).strip()
    if isinstance(exc, KeyError):
        text = f"missing key {text}"
    first = next((line for line in text.splitlines() if line.strip()), "")
    if not first:
        first = type(exc).__name__
    return first


def _bad_input_types() -> tuple[type[BaseException], ...]:
    types: list[type[BaseException]] = [ValueError, TypeError, FileNotFoundError, KeyError]
    try:
        import sqlalchemy.exc

        types.append(sqlalchemy.exc.SQLAlchemyError)
    except ImportError:  # pragma: no cover - sqlalchemy comes with optuna
        pass
    return tuple(types)


def run_main(prog: str, body: Callable[[], int | None], verbose: bool) -> int:
    """Run ``body``; turn bad input into a one-line error and exit status 2.

    :param prog: program name for the message.
    :param body: the command's work; returns an exit status or None (0).
    :param verbose: re-raise with the traceback instead.
    """
    if verbose:
        return body() or 0
    try:
        return body() or 0
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    except _bad_input_types() as exc:
        print(f"{prog}: error: {one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Exception as exc:
        print(
            f"{prog}: error: {type(exc).__name__}: {one_line(exc)} (run with --verbose for the "
            "traceback)",
            file=sys.stderr,
        )
        return EXIT_FAILURE


def wants_verbose(argv: Sequence[str] | None) -> bool:
    """Whether ``--verbose`` is among the arguments (checked before parsing)."""
    args = sys.argv[1:] if argv is None else argv
    return "--verbose" in args


def script_command(script: str, module: str | None = None) -> str:
    """How to run a console script of this Python's environment from the current folder.

    ``make demo`` installs into ``.venv`` without activating it, so a bare ``tensorboard`` is
    not on ``PATH``: the printed command names the script beside ``sys.executable``
    (``.venv/bin/tensorboard`` when that is below the current folder, else its absolute path),
    or, if there is no such script, ``<python> -m module``.

    >>> script_command("surely-no-such-script-sb3c", "http.server").endswith("-m http.server")
    True

    :param script: the console script's name, e.g. ``"tensorboard"``.
    :param module: the module that ``python -m`` runs instead, if the script is missing
        (default: ``script``).
    """
    import os
    import shlex
    from pathlib import Path

    python = Path(sys.executable)
    found = python.with_name(script + (".exe" if os.name == "nt" else ""))

    def shown(path: Path) -> str:
        absolute = path.absolute()
        try:
            return shlex.quote(str(absolute.relative_to(Path.cwd())))
        except ValueError:  # not below the current folder
            return shlex.quote(str(absolute))

    if found.is_file():
        return shown(found)
    return f"{shown(python)} -m {module or script}"
