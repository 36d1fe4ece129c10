"""Where a sweep or a tuning study lives: Optuna storage URLs and opening them.

``sqlite:///file.db``, ``postgresql://...`` (several machines on one server), ``journal:PATH`` or
``PATH.log`` (Optuna's journal file). :func:`make_storage` opens one with the trial heartbeat of
:mod:`sb3_continuing.experiments.trials` (a dead worker's trial is retried), waiting out another
command that creates the tables at the same moment; :func:`mask_password`,
:func:`without_password` and :func:`dashboard_command` are what the commands print.
"""

from __future__ import annotations

import importlib.util
import re
import shutil
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import optuna
from optuna.storages import BaseStorage, RDBStorage

from sb3_continuing.experiments.trials import RetryStale
from sb3_continuing.runs.command_line import script_command

__all__ = [
    "DEFAULT_GRACE_S",
    "DEFAULT_HEARTBEAT_S",
    "DEFAULT_MAX_RETRIES",
    "dashboard_command",
    "is_journal",
    "make_storage",
    "mask_password",
    "normalize_url",
    "without_password",
]

#: Tries to open a storage whose tables another command is creating at the same moment.
SCHEMA_ATTEMPTS = 3
DEFAULT_HEARTBEAT_S = 10
DEFAULT_GRACE_S = 60
#: Retries of a point that failed (an error, or a worker that stopped beating), per command.
DEFAULT_MAX_RETRIES = 1


def mask_password(url: str) -> str:
    """``scheme://user:***@host/db``: a storage URL safe to print."""
    return re.sub(r"(://[^:/@]+:)[^@]*@", r"\1***@", url)


def is_journal(url: str) -> bool:
    """Whether ``url`` names an Optuna journal file (``journal:PATH`` or ``*.log``)."""
    return url.startswith("journal:") or url.endswith((".log", ".journal"))


def normalize_url(url: str) -> str:
    """``postgresql://`` with the installed driver: SQLAlchemy 2.1 means psycopg 3 by it, this
    project installs psycopg2 (``postgresql+psycopg2://``)."""
    psycopg2_only = importlib.util.find_spec("psycopg") is None and importlib.util.find_spec(
        "psycopg2"
    )
    if url.startswith(("postgresql://", "postgres://")) and psycopg2_only:
        return "postgresql+psycopg2://" + url.split("://", 1)[1]
    return url


def make_storage(
    url: str,
    heartbeat_interval: int | None = DEFAULT_HEARTBEAT_S,
    grace_period: int | None = DEFAULT_GRACE_S,
    max_retries: int = DEFAULT_MAX_RETRIES,
) -> BaseStorage:
    """An Optuna storage for ``url``, with heartbeat and retry of dead workers' trials.

    :param url: ``sqlite:///file.db``, ``postgresql://...``, ``journal:PATH`` or ``PATH.log``.
    :param heartbeat_interval: seconds between heartbeats of a running trial (None: off).
    :param grace_period: seconds without heartbeat after which a trial counts as dead.
    :param max_retries: retries of one point after its worker stopped beating (the point's
        newest checkpoint is resumed, :func:`sb3_continuing.experiments.trials.RetryStale`).
    :raises ValueError: for a storage that cannot be reached (one line, password masked).
    """
    if is_journal(url):
        from optuna.storages.journal import JournalFileBackend, JournalStorage

        path = Path(url.removeprefix("journal:"))
        path.parent.mkdir(parents=True, exist_ok=True)
        return JournalStorage(JournalFileBackend(str(path)))
    if not re.match(r"^[a-z0-9+]+://", url):
        raise ValueError(
            f"storage {url!r} is not a URL; use sqlite:///FILE.db, postgresql://USER:PW@HOST/DB, "
            "journal:FILE or FILE.log"
        )
    url = normalize_url(url)
    engine_kwargs: dict[str, Any] = {}
    if url.startswith("sqlite:///"):
        path = Path(url.removeprefix("sqlite:///"))
        path.parent.mkdir(parents=True, exist_ok=True)
        engine_kwargs = {"connect_args": {"timeout": 60}}
    elif url.startswith("postgresql"):
        # A host that loses the network must notice within a heartbeat, not after TCP's
        # retransmissions give up (minutes): libpq's connect and send timeouts, keepalives.
        wait_s = max(2, int(heartbeat_interval or 10))
        engine_kwargs = {
            "pool_pre_ping": True,
            "connect_args": {
                "connect_timeout": wait_s,
                "tcp_user_timeout": wait_s * 1000,
                "keepalives": 1,
                "keepalives_idle": wait_s,
                "keepalives_interval": 1,
                "keepalives_count": 2,
            },
        }
    # Optuna marks the heartbeat and its retry callback experimental: the warning is noise on
    # every command line (and would make a one-line error three lines).
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        callback = None
        if heartbeat_interval is not None:
            callback = RetryStale(max_retries)
        try:
            for attempt in range(SCHEMA_ATTEMPTS):
                try:
                    return RDBStorage(
                        url,
                        engine_kwargs=engine_kwargs,
                        heartbeat_interval=heartbeat_interval,
                        grace_period=grace_period,
                        heartbeat_stale_trial_callback=callback,
                    )
                except Exception as exc:
                    # commands that open one new database at once all create its tables and
                    # stamp its schema version: the slower ones fail on what the first made
                    if not _schema_race(exc) or attempt == SCHEMA_ATTEMPTS - 1:
                        raise
                    time.sleep(0.5 * (attempt + 1))
            raise AssertionError("unreachable")  # pragma: no cover
        except ImportError as exc:
            raise ValueError(f"storage {mask_password(url)}: missing driver ({exc})") from None
        except Exception as exc:  # sqlalchemy's errors are many lines long: keep the first
            first = next((ln for ln in str(exc).splitlines() if ln.strip()), type(exc).__name__)
            raise ValueError(
                f"cannot reach storage {mask_password(url)}: {first.strip()}"
            ) from None


def _schema_race(exc: Exception) -> bool:
    """Whether opening a storage failed only because another command was creating its tables
    (sqlite: "table … already exists", "UNIQUE constraint failed: alembic_version…";
    PostgreSQL: "duplicate key value violates unique constraint", "… already exists")."""
    text = str(exc)
    version_stamp = "alembic_version" in text or "version_info" in text
    duplicate = "UNIQUE constraint failed" in text or "duplicate key value" in text
    return "already exists" in text or (version_stamp and duplicate)


def without_password(url: str) -> str:
    """``scheme://user@host/db``: the URL with its password left out (libpq then reads it from
    ``PGPASSWORD``, ``~/.pgpass`` or a ``PGSERVICE`` entry)."""
    return re.sub(r"(://[^:/@]+):[^@]*@", r"\1@", url)


def dashboard_command(url: str) -> str:
    """The ``optuna-dashboard`` command that watches this storage, runnable as printed.

    The executable is the one installed beside this Python (``.venv/bin/optuna-dashboard``)
    unless it is on ``PATH``; a password in the URL is left out, with a note saying where
    libpq takes it from.
    """
    target = normalize_url(url).removeprefix("journal:")
    bare = without_password(target)
    exe = "optuna-dashboard"
    if shutil.which(exe) is None:
        if not (Path(sys.executable).parent / exe).is_file():
            return f"pip install optuna-dashboard, then: {exe} {bare}"
        exe = script_command(exe)  # .venv/bin/optuna-dashboard: make demo does not activate
    note = "  (password left out: libpq reads PGPASSWORD or ~/.pgpass)" if bare != target else ""
    return f"{exe} {bare}{note}"
