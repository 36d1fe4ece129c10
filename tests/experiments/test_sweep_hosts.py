"""Sweeps across hosts, tested as hosts: two network namespaces, each a "host" with its own
hostname and two sweep workers (one ``--n-jobs 2`` command, the same on both), against a
PostgreSQL server that listens only on a bridge of this machine; one host's link goes down
mid-trial for longer than the grace period, then comes back.

Nothing leaves the machine: the addresses (10.213.X.0/24) exist only on a bridge and veth pairs
that the test makes and removes (also when it fails), and the server is the test's own
(``initdb`` in a temporary folder, stopped at the end), so the shared server is never
restarted. The password is in a ``.pgpass`` file (``PGPASSFILE``), never in a command line.

Needs root, ``ip netns``, ``unshare`` and PostgreSQL's server binaries; it skips with one line
where any is missing. ``.ci/run`` runs it after ``make test``.
"""

from __future__ import annotations

import contextlib
import glob
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import optuna
import pandas as pd
import pytest
import yaml

from sb3_continuing.experiments.sweep import grid_status, make_storage

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]
HOSTS = ("host-a", "host-b")
STEPS = 1000
SETTINGS = [
    {"name": "reset", "env": "ContinuingReacher-reset"},
    {"name": "noreset", "env": "ContinuingReacher-noreset"},
]
SEEDS = 4  # 2 settings x 4 seeds = 8 points
HEARTBEAT_S, GRACE_S = 1, 8
TINY = {
    "learning_starts": 50,
    "batch_size": 32,
    "buffer_size": 2000,
    "log_interval_steps": 100,
    "policy_kwargs": {"net_arch": [32]},
}


def _run(*cmd: str, check: bool = True) -> subprocess.CompletedProcess[str]:
    done = subprocess.run(list(cmd), capture_output=True, text=True, timeout=60)
    if check and done.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)}: {done.stderr.strip() or done.stdout.strip()}")
    return done


def _skip_unless_possible() -> str:
    """The PostgreSQL bin folder, or a skip saying what is missing."""
    if os.geteuid() != 0:
        pytest.skip("multi-host sweep test: needs root (ip netns, veth pairs)")
    for tool in ("ip", "unshare", "su"):
        if shutil.which(tool) is None:
            pytest.skip(f"multi-host sweep test: {tool} is not installed")
    bins = sorted(glob.glob("/usr/lib/postgresql/*/bin/initdb"))
    if not bins:
        pytest.skip("multi-host sweep test: no PostgreSQL server binaries (bash .ci/postgres.sh)")
    probe = f"sb3c-probe-{os.getpid()}"
    added = _run("ip", "netns", "add", probe, check=False)
    if added.returncode != 0:
        pytest.skip(
            f"multi-host sweep test: ip netns is not permitted here ({added.stderr.strip()})"
        )
    _run("ip", "netns", "del", probe, check=False)
    return str(Path(bins[-1]).parent)


@contextlib.contextmanager
def _network(x: int) -> Iterator[tuple[str, dict[str, tuple[str, str, str]]]]:
    """A bridge 10.213.x.1/24 in this namespace and one namespace per host on a veth pair.

    Yields the server address and ``{host: (namespace, its interface, its address)}``.
    """
    bridge = f"sb3cbr{x}"
    hosts: dict[str, tuple[str, str, str]] = {}
    try:
        _run("ip", "link", "add", bridge, "type", "bridge")
        _run("ip", "addr", "add", f"10.213.{x}.1/24", "dev", bridge)
        _run("ip", "link", "set", bridge, "up")
        for i, host in enumerate(HOSTS):
            ns, outside, inside = f"sb3c-{x}-{host}", f"sb3c{x}o{i}", f"sb3c{x}i{i}"
            address = f"10.213.{x}.{10 + i}"
            hosts[host] = (ns, inside, address)
            _run("ip", "netns", "add", ns)
            _run("ip", "link", "add", outside, "type", "veth", "peer", "name", inside)
            _run("ip", "link", "set", outside, "master", bridge, "up")
            _run("ip", "link", "set", inside, "netns", ns)
            _run("ip", "-n", ns, "addr", "add", f"{address}/24", "dev", inside)
            _run("ip", "-n", ns, "link", "set", inside, "up")
            _run("ip", "-n", ns, "link", "set", "lo", "up")
        yield f"10.213.{x}.1", hosts
    finally:
        for ns, _, _ in hosts.values():
            pids = _run("ip", "netns", "pids", ns, check=False).stdout.split()
            for pid in pids:
                with contextlib.suppress(ProcessLookupError, ValueError):
                    os.kill(int(pid), signal.SIGKILL)
            _run("ip", "netns", "del", ns, check=False)  # takes its veth pair along
        _run("ip", "link", "del", bridge, check=False)


@contextlib.contextmanager
def _postgres(bindir: str, address: str, port: int, password: str) -> Iterator[None]:
    """The test's own PostgreSQL, listening on ``address`` only, database and user ``sb3c``."""
    data = Path(tempfile.mkdtemp(prefix="sb3c-pg-"))
    shutil.chown(data, "postgres", "postgres")

    def as_postgres(command: str) -> None:
        _run("su", "postgres", "-s", "/bin/sh", "-c", command)

    try:
        as_postgres(
            f"{bindir}/initdb -D {data}/db -U postgres --auth-local=trust -E UTF8 >/dev/null"
        )
        with (data / "db" / "pg_hba.conf").open("a") as f:
            f.write(f"host sb3c sb3c {address.rsplit('.', 1)[0]}.0/24 scram-sha-256\n")
        options = f"-c listen_addresses={address} -c port={port} -c unix_socket_directories={data}"
        as_postgres(f"{bindir}/pg_ctl -D {data}/db -l {data}/log -w -o '{options}' start")
        psql = f"{bindir}/psql -h {data} -p {port} -U postgres -qc"
        as_postgres(f"{psql} \"CREATE USER sb3c WITH PASSWORD '{password}'\"")
        as_postgres(f'{psql} "CREATE DATABASE sb3c OWNER sb3c"')
        yield
    finally:
        _run("su", "postgres", "-s", "/bin/sh", "-c",
             f"{bindir}/pg_ctl -D {data}/db -m immediate -w stop", check=False)  # fmt: skip
        shutil.rmtree(data, ignore_errors=True)


def _experiment(path: Path) -> Path:
    path.write_text(
        yaml.safe_dump(
            {
                "figure": "fig:test",
                "conf": "continuing_sac.yml",
                "preset": "paper",
                "seeds": SEEDS,
                "n_timesteps": STEPS,
                "budget": {"paper": {"hyperparams": TINY}},
                "settings": SETTINGS,
            }
        )
    )
    return path


def _wait(what: str, predicate: object, timeout: float, procs: list) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():  # type: ignore[operator]
        for proc, log in procs:
            if proc.poll() is not None:
                raise AssertionError(f"a host's sweep ended early: {Path(log).read_text()}")
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.25)


def test_two_hosts_a_cut_and_a_return(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    bindir = _skip_unless_possible()
    x = random.randint(100, 250)
    password = f"pw{random.randint(0, 10**9)}"
    port = random.randint(20000, 30000)
    with _network(x) as (server, hosts), _postgres(bindir, server, port, password):
        pgpass = tmp_path / "pgpass"
        pgpass.write_text(f"{server}:{port}:sb3c:sb3c:{password}\n")
        pgpass.chmod(0o600)
        monkeypatch.setenv("PGPASSFILE", str(pgpass))
        url = f"postgresql://sb3c@{server}:{port}/sb3c"  # no password: libpq reads PGPASSFILE
        exp = _experiment(tmp_path / "exp.yml")
        log_dir = tmp_path / "runs"
        sweep = [
            sys.executable, "-m", "sb3_continuing.sweep", "-conf", str(exp), "--storage", url,
            "--study-name", "hosts", "--log-dir", str(log_dir), "--n-jobs", "2",
            "--heartbeat-interval", str(HEARTBEAT_S), "--grace-period", str(GRACE_S),
            "--checkpoint-interval-steps", "100", "--max-retries", "3",
        ]  # fmt: skip
        env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(ROOT)}
        procs = []
        for host, (ns, _, _) in hosts.items():
            log = tmp_path / f"{host}.log"
            command = [
                "ip", "netns", "exec", ns, "unshare", "--uts", "sh", "-c",
                f'hostname {host} && exec "$@"', "sh", *sweep,
            ]  # fmt: skip
            with log.open("w") as out:
                procs.append(
                    (
                        subprocess.Popen(
                            command, cwd=ROOT, env=env, stdout=out, stderr=subprocess.STDOUT
                        ),
                        log,
                    )
                )
            assert password not in " ".join(command)
        storage = make_storage(url, heartbeat_interval=None)
        _wait("the study", lambda: "hosts" in optuna.get_all_study_names(storage), 120, procs)
        study = optuna.load_study(study_name="hosts", storage=storage)

        def running_on_a_with_checkpoint() -> list[optuna.trial.FrozenTrial]:
            found = []
            for t in study.get_trials(states=[optuna.trial.TrialState.RUNNING]):
                run_dir = t.user_attrs.get("run_dir")
                on_a = t.user_attrs.get("hostname") == "host-a" and run_dir
                if on_a and list((Path(str(run_dir)) / "checkpoints").glob("step_*")):
                    found.append(t)
            return found

        _wait("host-a mid-trial", lambda: running_on_a_with_checkpoint(), 300, procs)
        ns_a, link_a, _ = hosts["host-a"]
        _run("ip", "-n", ns_a, "link", "set", link_a, "down")  # the cut
        cut_at = time.monotonic()
        cut = {t.number: t for t in study.get_trials() if t.state.name == "RUNNING"}
        lost = {n: t for n, t in cut.items() if t.user_attrs.get("hostname") == "host-a"}
        assert lost
        at_cut = {}  # the last logged window and the newest checkpoint of each, at the cut
        for n, t in lost.items():
            run_dir = Path(t.user_attrs["run_dir"])
            progress = run_dir / "progress.csv"
            rows = []
            if progress.is_file() and progress.stat().st_size > 0:
                rows = pd.read_csv(progress)["time/total_timesteps"].tolist()
            steps = [int(p.name.split("_")[1]) for p in (run_dir / "checkpoints").glob("step_*")]
            at_cut[n] = (rows[-1] if rows else 0, max(steps, default=0))

        def retried_on_b() -> bool:
            trials = study.get_trials()
            for n in lost:
                if trials[n].state != optuna.trial.TrialState.FAIL:
                    return False
                retries = [t for t in trials if t.user_attrs.get("retry_of") == n]
                if not any(t.user_attrs.get("hostname") == "host-b" for t in retries):
                    return False
            return True

        _wait("host-b to take over host-a's trials", retried_on_b, 300, procs)
        assert time.monotonic() - cut_at > GRACE_S
        _run("ip", "-n", ns_a, "link", "set", link_a, "up")  # the return
        down_s = time.monotonic() - cut_at
        for proc, log in procs:
            assert proc.wait(timeout=600) == 0, log.read_text()
        for ns, _, _ in hosts.values():  # nothing left running (multiprocessing's resource
            # tracker ends a moment after its parent)
            deadline = time.monotonic() + 20
            while (pids := _run("ip", "netns", "pids", ns).stdout.split()) and (
                time.monotonic() < deadline
            ):
                time.sleep(0.5)
            assert pids == [], _run("ps", "-o", "pid,args", "-p", ",".join(pids)).stdout

        trials = study.get_trials()
        status = grid_status(study, len(SETTINGS) * SEEDS)
        assert status.done
        assert status.running == status.waiting == 0
        complete = [t for t in trials if t.state == optuna.trial.TrialState.COMPLETE]
        points = sorted((t.params["setting"], t.params["seed"]) for t in complete)
        assert points == sorted((s["name"], k) for s in SETTINGS for k in range(SEEDS))  # once
        # both hosts ran trials (on a quiet machine host-b may finish every point while host-a
        # is cut off: host-a's trials are then the lost ones, failed and retried on host-b)
        assert {t.user_attrs["hostname"] for t in trials if "hostname" in t.user_attrs} == set(
            HOSTS
        )
        assert {t.user_attrs["hostname"] for t in complete} <= set(HOSTS)
        log_a = (tmp_path / "host-a.log").read_text()
        assert "storage unreachable" in log_a
        assert "Traceback" not in log_a + (tmp_path / "host-b.log").read_text()
        for n, old in lost.items():
            retry = next(t for t in complete if t.params == old.params)
            assert retry.user_attrs["hostname"] == "host-b"
            assert retry.user_attrs["resume"] is True  # from the checkpoint, where there was one
            assert f"trial {n} is FAIL in the storage: another worker took it over" in log_a
        for setting in SETTINGS:
            for seed in range(SEEDS):
                run_dir = log_dir / setting["name"] / f"seed_{seed}"
                assert [p.name for p in run_dir.rglob("progress.csv")] == ["progress.csv"]
                steps = pd.read_csv(run_dir / "progress.csv")["time/total_timesteps"].tolist()
                assert steps == list(range(100, STEPS + 100, 100)), (run_dir, steps)
                assert (run_dir / "model.zip").is_file()
                assert not list(run_dir.glob("checkpoints/.tmp-*"))
        print(
            f"\ncut host-a for {down_s:.0f} s (grace {GRACE_S} s): trials {sorted(lost)} resumed "
            f"on host-b; {len(trials)} trials for {len(points)} points; at the cut (last window, "
            f"newest checkpoint): {at_cut}"
        )
