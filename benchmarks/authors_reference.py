"""The authors' own SAC on continuing Reacher, logged in this project's ``progress.csv`` columns.

    python benchmarks/authors_reference.py --authors-repo PATH --seed 1 --steps 300000
    python benchmarks/authors_reference.py --authors-repo PATH --seed 1 --steps 300000 --no-reset

Runs ``robot/sim/sac_continuous_action_original.py`` of a checkout of
``homayoonfarrahi/embodiment-resets-study`` (given by path; never a dependency of this project,
never copied into it) as that repository's README runs it, with the average-reward update
(``--r_pi_update --env_id ReacherNoReset-v5 --torch_threads 1 --no-cuda``; with time-based resets,
the task's registered 50-step limit, unless ``--no-reset``, which passes ``--no_reset True``).
Every other setting is the script's default.

**The one fix.** At commit ``0a8e353`` the script unpacks five values from ``Actor.get_action``,
which returns four, at its five call sites (three that choose the action, two in the temperature
update), and so crashes at step 5,000, when learning starts. This script reads the authors' file,
turns each of those five unpackings into one of four values (:data:`FIX`; it stops, with one line,
if the file does not have exactly those five) and runs the result in memory, with the original
file's name as ``__file__``; nothing else is changed, and nothing is written (the checkout and
this repository hold no changed copy).

**What is logged.** The authors' script prints ``global_step=T, r_bar=R`` every 1,000 steps, R the
mean reward of those 1,000 steps. Continuing Reacher's sparse reward is 100 at a goal reach and 0
otherwise, so the window's reaches are ``R · 1000 / 100`` (checked to be a whole number). Each line
becomes a row of ``{out}/seed_{seed}/progress.csv`` as it arrives (a stopped run keeps its rows):
``time/total_timesteps``, ``continuing/avg_reward`` (R), ``continuing/goal_reaches`` (the count
so far, as this project's runs log it), ``time/time_elapsed`` and ``time/fps``. Beside it,
``config.yml`` (the label that :mod:`sb3_continuing.experiments.plot` and
``benchmarks/repro_table.py`` group
by) and ``reference.json`` (the authors' commit, the command, the fix, the package versions, the
CPU). The script's own TensorBoard folder goes to ``--work-dir`` (default
``runs/authors_reference``).

**Its environment.** The authors pin Python 3.11 and their ``requirements.txt`` (torch 2.0.1,
mujoco 2.3.6, gymnasium 1.0.0, stable-baselines3 2.4.0, ...). ``--venv DIR`` (default
``.venv-authors``, git-ignored) is made with ``python3 -m venv`` and those requirements, then
``pip install -e`` of the checkout, the first time it is missing; ``--python PATH`` uses an
interpreter that has them already.

The script has no checkpoints: a run that is stopped cannot be resumed, and an existing
``progress.csv`` is refused unless ``--overwrite``.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import re
import subprocess
import sys
import time
from collections.abc import Iterable, Sequence
from pathlib import Path

SCRIPT = Path("robot/sim/sac_continuous_action_original.py")
#: The fix: each five-value unpacking of ``actor.get_action`` (which returns four) as four.
FIX = (
    ("actions, _, _, _, _ = actor.get_action(", "actions, _, _, _ = actor.get_action("),
    ("_, log_pi, mean, std, _ = actor.get_action(", "_, log_pi, mean, std = actor.get_action("),
)
FIX_SITES = 5
#: Continuing Reacher's sparse reward at a goal reach (0 at every other step).
REACH_REWARD = 100.0
LOG_LINE = re.compile(r"^global_step=(\d+), r_bar=(\S+)$")
COLUMNS = (
    "time/total_timesteps",
    "continuing/avg_reward",
    "continuing/goal_reaches",
    "time/time_elapsed",
    "time/fps",
)
PACKAGES = ("torch", "numpy", "mujoco", "gymnasium", "gymnasium-robotics", "stable-baselines3")


def fixed_source(text: str) -> str:
    """The authors' script with :data:`FIX` applied: exactly :data:`FIX_SITES` replacements.

    >>> fixed_source("a\\nactions, _, _, _, _ = actor.get_action(x)\\n" * 3
    ...              + "_, log_pi, mean, std, _ = actor.get_action(y)\\n" * 2).count(", _, _, _ =")
    3
    """
    count = sum(text.count(old) for old, _ in FIX)
    if count != FIX_SITES:
        raise ValueError(
            f"expected {FIX_SITES} five-value unpackings of actor.get_action in {SCRIPT}, found "
            f"{count}: this script knows the fix for commit 0a8e353 only"
        )
    for old, new in FIX:
        text = text.replace(old, new)
    return text


def reaches_in_window(r_bar: float, window: int = 1000) -> int:
    """Goal reaches in a window whose mean sparse reward is ``r_bar`` (100 per reach).

    >>> reaches_in_window(0.3)
    3
    >>> reaches_in_window(0.25)
    Traceback (most recent call last):
    ...
    ValueError: r_bar 0.25 over 1000 steps is not a whole number of reaches of reward 100.0
    """
    count = r_bar * window / REACH_REWARD
    if abs(count - round(count)) > 1e-6:
        raise ValueError(
            f"r_bar {r_bar} over {window} steps is not a whole number of reaches of reward "
            f"{REACH_REWARD}"
        )
    return round(count)


def progress_rows(lines: Iterable[str], start: float) -> Iterable[dict[str, float]]:
    """One ``progress.csv`` row per ``global_step=T, r_bar=R`` line of the authors' output.

    >>> rows = list(progress_rows(["steps: 0", "global_step=999, r_bar=0.0",
    ...                            "global_step=1999, r_bar=0.2"], start=time.time()))
    >>> [(r["time/total_timesteps"], r["continuing/goal_reaches"]) for r in rows]
    [(1000, 0), (2000, 2)]
    """
    reaches = 0
    for line in lines:
        match = LOG_LINE.match(line.strip())
        if match is None:
            continue
        steps = int(match.group(1)) + 1
        r_bar = float(match.group(2))
        reaches += reaches_in_window(r_bar)
        elapsed = time.time() - start
        yield {
            "time/total_timesteps": steps,
            "continuing/avg_reward": r_bar,
            "continuing/goal_reaches": reaches,
            "time/time_elapsed": int(elapsed),
            "time/fps": int(steps / elapsed) if elapsed > 0 else 0,
        }


def authors_command(seed: int, steps: int, no_reset: bool) -> list[str]:
    """The authors' arguments (their README's continuing Reacher, one CPU thread)."""
    argv = ["--r_pi_update", "--env_id", "ReacherNoReset-v5", "--seed", str(seed)]
    argv += ["--total_timesteps", str(steps), "--torch_threads", "1", "--no-cuda"]
    return argv + (["--no_reset", "True"] if no_reset else [])


#: What the child interpreter runs: the authors' file with the fix (given as JSON pairs), compiled
#: under the original file's name; nothing is written.
RUNNER = """
import json, sys
path, fix = sys.argv[1], json.loads(sys.argv[2])
sys.argv = [path] + sys.argv[3:]
text = open(path).read()
for old, new in fix:
    text = text.replace(old, new)
exec(compile(text, path, "exec"), {"__name__": "__main__", "__file__": path})
"""


def ensure_venv(venv: Path, repo: Path) -> Path:
    """The interpreter of ``venv``, made with the authors' requirements if it is missing."""
    python = venv / "bin" / "python"
    if (venv / ".installed").is_file():
        return python
    print(f"making {venv} with {repo / 'requirements.txt'} (once)", flush=True)
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    pip = [str(python), "-m", "pip", "install", "-q"]
    subprocess.run([*pip, "-r", str(repo / "requirements.txt")], check=True)
    subprocess.run([*pip, "-e", str(repo)], check=True)
    (venv / ".installed").touch()
    return python


def package_versions(python: Path) -> dict[str, str]:
    """Versions of :data:`PACKAGES` in the authors' environment."""
    code = (
        "import importlib.metadata as m, json, sys\n"
        "out = {}\n"
        "for p in sys.argv[1:]:\n"
        "    try: out[p] = m.version(p)\n"
        "    except m.PackageNotFoundError: out[p] = None\n"
        "print(json.dumps(out))"
    )
    result = subprocess.run(
        [str(python), "-c", code, *PACKAGES], capture_output=True, text=True, check=True
    )
    return dict(json.loads(result.stdout))


def cpu_name() -> str:
    """``model name``, family and model of ``/proc/cpuinfo`` (the float kernels depend on them)."""
    fields: dict[str, str] = {}
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = line.partition(":")
            fields.setdefault(key.strip(), value.strip())
    except OSError:
        return platform.processor() or "unknown"
    return (
        f"{fields.get('model name', 'unknown')} (family {fields.get('cpu family', '?')}, "
        f"model {fields.get('model', '?')})"
    )


def authors_commit(repo: Path) -> str:
    result = subprocess.run(
        ["git", "-C", str(repo), "rev-parse", "HEAD"], capture_output=True, text=True
    )
    return result.stdout.strip() if result.returncode == 0 else "unknown"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--authors-repo", required=True, type=Path, help="checkout of the authors' repository"
    )
    parser.add_argument(
        "--seed", type=int, default=1, help="the script's --seed (default 1, its own)"
    )
    parser.add_argument("--steps", type=int, required=True, help="the script's --total_timesteps")
    parser.add_argument(
        "--no-reset", action="store_true", help="without time-based resets (--no_reset True)"
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help="results folder (default results/authors_reference/ReacherNoReset-v5-{reset|noreset})",
    )
    parser.add_argument(
        "--venv", type=Path, default=Path(".venv-authors"), help="the authors' environment"
    )
    parser.add_argument(
        "--python", type=Path, default=None, help="an interpreter with the authors' requirements"
    )
    parser.add_argument("--work-dir", type=Path, default=Path("runs/authors_reference"))
    parser.add_argument("--overwrite", action="store_true", help="replace an existing progress.csv")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    repo = args.authors_repo.resolve()
    script = repo / SCRIPT
    if not script.is_file():
        parser.error(
            f"--authors-repo {args.authors_repo}: no {SCRIPT} there "
            "(a checkout of embodiment-resets-study?)"
        )
    if args.steps <= 0:
        parser.error(f"--steps must be a positive integer, got {args.steps}")
    try:
        fixed_source(script.read_text())
    except ValueError as error:
        parser.error(str(error))
    kind = "noreset" if args.no_reset else "reset"
    out = (
        args.out or Path("results/authors_reference") / f"ReacherNoReset-v5-{kind}"
    ) / f"seed_{args.seed}"
    progress = out / "progress.csv"
    if progress.is_file() and not args.overwrite:
        parser.error(
            f"{progress} exists (the authors' script cannot resume): --overwrite to replace it"
        )
    python = args.python or ensure_venv(args.venv.resolve(), repo)
    if not Path(python).is_file():
        parser.error(f"--python {python}: no such interpreter")
    work = (args.work_dir / f"{kind}_seed_{args.seed}").resolve()
    work.mkdir(parents=True, exist_ok=True)
    out.mkdir(parents=True, exist_ok=True)
    command = authors_command(args.seed, args.steps, args.no_reset)
    label = "authors' code, " + ("without resets" if args.no_reset else "with resets")
    (out / "config.yml").write_text(
        f"algo: authors_sac\nenv: ReacherNoReset-v5\nseed: {args.seed}\nn_timesteps: {args.steps}\n"
        f'extra:\n  label: "{label}"\n  setting: authors_{kind}\n'
    )
    (out / "reference.json").write_text(
        json.dumps(
            {
                "authors_commit": authors_commit(repo),
                "script": str(SCRIPT),
                "command": ["python", SCRIPT.name, *command],
                "fix": [{"from": old, "to": new} for old, new in FIX],
                "packages": package_versions(Path(python)),
                "python": subprocess.run(
                    [str(python), "--version"], capture_output=True, text=True
                ).stdout.strip(),
                "cpu": cpu_name(),
            },
            indent=2,
        )
        + "\n"
    )
    env = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", PYTHONUNBUFFERED="1")
    env.setdefault("MUJOCO_GL", "egl")
    print(
        f"authors' script, seed {args.seed}, {args.steps} steps ({kind}) -> {progress}", flush=True
    )
    start = time.time()
    process = subprocess.Popen(
        [str(python), "-c", RUNNER, str(script), json.dumps(FIX), *command],
        cwd=work,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        bufsize=1,
    )
    assert process.stdout is not None
    log = (work / "stdout.log").open("w")
    with progress.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=COLUMNS)
        writer.writeheader()

        def lines() -> Iterable[str]:
            assert process.stdout is not None
            for line in process.stdout:
                log.write(line)
                yield line

        try:
            for row in progress_rows(lines(), start):
                writer.writerow(row)
                handle.flush()
                if row["time/total_timesteps"] % 10000 == 0:
                    print(
                        f"step {row['time/total_timesteps']}: "
                        f"{row['continuing/goal_reaches']} reaches, "
                        f"{row['time/fps']} steps/s",
                        flush=True,
                    )
        except KeyboardInterrupt:
            process.terminate()
            process.wait()
            print(f"stopped; {progress} keeps the rows so far", file=sys.stderr)
            return 130
    code = process.wait()
    log.close()
    if code != 0:
        print(f"the authors' script exited with {code}: see {work / 'stdout.log'}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
