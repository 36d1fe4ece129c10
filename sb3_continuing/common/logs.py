"""Run logs that go on where a checkpoint left them: an SB3 logger on a run folder whose
``progress.csv`` keeps its rows up to the checkpoint's step and continues below them
(:func:`open_logger`, :func:`trim_progress_csv`). The algorithm appends to its CSV this way when a
``learn`` continues (``reset_num_timesteps=False``); resumes (:mod:`sb3_continuing.runs.resume`)
reopen every format.
"""

from __future__ import annotations

import csv
import json
import os
from collections.abc import Sequence
from pathlib import Path

from stable_baselines3.common.logger import (
    CSVOutputFormat,
    HumanOutputFormat,
    JSONOutputFormat,
    KVWriter,
    Logger,
    TensorBoardOutputFormat,
    make_output_format,
)

__all__ = ["STEP_COLUMN", "open_logger", "trim_progress_csv"]

STEP_COLUMN = "time/total_timesteps"


def trim_progress_csv(path: str | Path, step: int) -> tuple[list[str], int]:
    """Drop the rows of an SB3 ``progress.csv`` logged after ``step``; return (header, kept).

    :param path: the CSV file (nothing happens if it does not exist).
    :param step: the checkpoint's step; rows whose ``time/total_timesteps`` is larger go.
    """
    path = Path(path)
    if not path.is_file():
        return [], 0
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        return [], 0
    header, body = rows[0], rows[1:]
    if STEP_COLUMN in header:
        col = header.index(STEP_COLUMN)
        body = [r for r in body if col >= len(r) or not r[col] or float(r[col]) <= step]
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w", newline="") as f:
        writer = csv.writer(f, lineterminator="\n")
        writer.writerow(header)
        writer.writerows(body)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    return header, len(body)


def _appending_csv(path: Path, step: int) -> CSVOutputFormat:
    header, _ = trim_progress_csv(path, step)
    fmt = CSVOutputFormat.__new__(CSVOutputFormat)
    fmt.file = path.open("r+" if path.exists() else "w+")
    fmt.file.seek(0, os.SEEK_END)
    fmt.keys = list(header)
    fmt.separator = ","
    fmt.quotechar = '"'
    return fmt


def _appending_json(path: Path, step: int) -> JSONOutputFormat:
    if path.is_file():
        kept = [
            line
            for line in path.read_text().splitlines()
            if line.strip() and float(json.loads(line).get(STEP_COLUMN, 0)) <= step
        ]
        path.write_text("".join(line + "\n" for line in kept))
    fmt = JSONOutputFormat.__new__(JSONOutputFormat)
    fmt.file = path.open("a")
    return fmt


def open_logger(
    folder: str | Path, formats: Sequence[str], resume_step: int | None = None
) -> Logger:
    """An SB3 logger on ``folder``; with ``resume_step``, append to the run's existing logs.

    With ``resume_step``, ``progress.csv`` keeps its rows up to that step and continues below
    them, TensorBoard hides the events after it (``purge_step``), ``log.txt`` is appended.

    :param folder: the run's log folder.
    :param formats: SB3 format names: ``stdout``, ``csv``, ``tensorboard``, ``log``, ``json``.
    :param resume_step: the step of the checkpoint that the run resumes from.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    outputs: list[KVWriter] = []
    for fmt in formats:
        if resume_step is None or fmt == "stdout":
            outputs.append(make_output_format(fmt, str(folder)))
        elif fmt == "csv":
            outputs.append(_appending_csv(folder / "progress.csv", resume_step))
        elif fmt == "tensorboard":
            from torch.utils.tensorboard import SummaryWriter

            tb = TensorBoardOutputFormat.__new__(TensorBoardOutputFormat)
            tb.writer = SummaryWriter(log_dir=str(folder), purge_step=resume_step + 1)
            tb._is_closed = False
            outputs.append(tb)
        elif fmt == "json":
            outputs.append(_appending_json(folder / "progress.json", resume_step))
        elif fmt == "log":
            outputs.append(HumanOutputFormat(open(folder / "log.txt", "a")))  # noqa: SIM115
        else:
            raise ValueError(
                f"unknown log format {fmt!r}; accepted: stdout, csv, tensorboard, log, json"
            )
    return Logger(folder=str(folder), output_formats=outputs)
