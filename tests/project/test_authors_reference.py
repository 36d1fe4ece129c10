"""benchmarks/authors_reference.py: the one fix, the log parsing and the files it writes.

The authors' real script needs their pinned environment (torch 2.0.1 and more, several GB), so
these tests run a small checkout of the same shape: a script at the authors' path that crashes
unless all five five-value unpackings are fixed, and prints the authors' log lines.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from types import ModuleType

import pandas as pd
import pytest
import yaml
from benchmark_scripts import load_benchmark

# Five call sites as at commit 0a8e353 (three choose actions, two in the temperature update);
# get_action returns four values, so an unfixed site raises ValueError.
FAKE = """
import sys
from dataclasses import dataclass


def get_action():
    return 1, 2, 3, 4


class Actor:
    get_action = staticmethod(get_action)


actor = Actor()
if __name__ == "__main__":
    args = sys.argv[1:]
    steps = int(args[args.index("--total_timesteps") + 1])
    actions, _, _, _, _ = actor.get_action()
    actions, _, _, _, _ = actor.get_action()
    actions, _, _, _, _ = actor.get_action()
    _, log_pi, mean, std, _ = actor.get_action()
    _, log_pi, mean, std, _ = actor.get_action()
    print("obs: Box(...)")
    print("file", __file__.rsplit("/", 3)[-3:])
    for t in range(steps):
        if (t + 1) % 1000 == 0:
            # 0, 2, 5 reaches per window: mean rewards 0.0, 0.2, 0.5
            print(f"global_step={t}, r_bar={[0.0, 0.2, 0.5][(t // 1000) % 3]}")
"""


@pytest.fixture(scope="module")
def reference() -> ModuleType:
    return load_benchmark("authors_reference")


def _checkout(tmp_path: Path, text: str = FAKE) -> Path:
    script = tmp_path / "authors" / "robot" / "sim" / "sac_continuous_action_original.py"
    script.parent.mkdir(parents=True)
    script.write_text(text)
    return tmp_path / "authors"


def test_the_fix_turns_exactly_five_unpackings_into_four(reference: ModuleType) -> None:
    fixed = reference.fixed_source(FAKE)
    assert fixed.count("actions, _, _, _ = actor.get_action(") == 3
    assert fixed.count("_, log_pi, mean, std = actor.get_action(") == 2
    assert ", _, _, _, _ =" not in fixed
    assert "log_pi, mean, std, _ =" not in fixed
    # the rest of the file is unchanged
    assert (
        fixed.replace(", _, _, _ =", ", _, _, _, _ =").replace("mean, std =", "mean, std, _ =")
        == FAKE
    )
    with pytest.raises(ValueError, match=r"expected 5 five-value unpackings .* found 4"):
        reference.fixed_source(FAKE.replace("actions, _, _, _, _ =", "actions, _, _, _ =", 1))


def test_reaches_come_from_the_sparse_reward_of_each_window(reference: ModuleType) -> None:
    assert reference.reaches_in_window(0.0) == 0
    assert reference.reaches_in_window(13.6) == 136  # 136 reaches of 100 in 1,000 steps
    with pytest.raises(ValueError, match="not a whole number of reaches"):
        reference.reaches_in_window(0.05)


def test_a_run_writes_progress_config_and_reference(reference: ModuleType, tmp_path: Path) -> None:
    repo = _checkout(tmp_path)
    out = tmp_path / "results"
    argv = ["--authors-repo", str(repo), "--seed", "3", "--steps", "5000", "--out", str(out)]
    argv += ["--python", sys.executable, "--work-dir", str(tmp_path / "work")]
    assert reference.main(argv) == 0
    progress = pd.read_csv(out / "seed_3" / "progress.csv")
    assert list(progress["time/total_timesteps"]) == [1000, 2000, 3000, 4000, 5000]
    assert list(progress["continuing/avg_reward"]) == [0.0, 0.2, 0.5, 0.0, 0.2]
    assert list(progress["continuing/goal_reaches"]) == [0, 2, 7, 7, 9]  # the count so far
    config = yaml.safe_load((out / "seed_3" / "config.yml").read_text())
    assert config["extra"]["label"] == "authors' code, with resets"
    assert config["seed"] == 3
    info = json.loads((out / "seed_3" / "reference.json").read_text())
    assert info["command"][2:] == [
        "--r_pi_update", "--env_id", "ReacherNoReset-v5", "--seed", "3",
        "--total_timesteps", "5000", "--torch_threads", "1", "--no-cuda",
    ]  # fmt: skip
    assert info["fix"][0]["to"] == "actions, _, _, _ = actor.get_action("
    # the script ran under its own name, and nothing was written into the checkout
    log = (tmp_path / "work" / "reset_seed_3" / "stdout.log").read_text()
    assert "['robot', 'sim', 'sac_continuous_action_original.py']" in log
    assert sorted(p.name for p in (repo / "robot" / "sim").iterdir()) == [
        "sac_continuous_action_original.py"
    ]
    assert (repo / "robot" / "sim" / "sac_continuous_action_original.py").read_text() == FAKE


def test_without_resets_and_a_label_to_match(reference: ModuleType, tmp_path: Path) -> None:
    repo = _checkout(tmp_path)
    argv = ["--authors-repo", str(repo), "--steps", "1000", "--no-reset", "--out", str(tmp_path)]
    argv += ["--python", sys.executable, "--work-dir", str(tmp_path / "work")]
    assert reference.main(argv) == 0
    info = json.loads((tmp_path / "seed_1" / "reference.json").read_text())
    assert info["command"][-2:] == ["--no_reset", "True"]
    config = yaml.safe_load((tmp_path / "seed_1" / "config.yml").read_text())
    assert config["extra"]["label"] == "authors' code, without resets"


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--steps", "0"], "--steps must be a positive integer, got 0"),
        (["--steps", "10", "--python", "/no/such/python"], "--python /no/such/python: no such"),
    ],
)
def test_bad_arguments_stop_with_one_line(
    reference: ModuleType, tmp_path: Path, capsys, extra, message
) -> None:
    repo = _checkout(tmp_path)
    with pytest.raises(SystemExit) as stop:
        reference.main(["--authors-repo", str(repo), "--out", str(tmp_path / "o"), *extra])
    assert stop.value.code == 2
    assert message in capsys.readouterr().err.strip().splitlines()[-1]


def test_a_checkout_without_the_script_or_a_finished_run_is_refused(
    reference: ModuleType, tmp_path: Path, capsys
) -> None:
    with pytest.raises(SystemExit):
        reference.main(["--authors-repo", str(tmp_path), "--steps", "10"])
    assert "no robot/sim/sac_continuous_action_original.py there" in capsys.readouterr().err
    repo = _checkout(tmp_path)
    (tmp_path / "o" / "seed_1").mkdir(parents=True)
    (tmp_path / "o" / "seed_1" / "progress.csv").write_text("x\n")
    with pytest.raises(SystemExit):
        reference.main(["--authors-repo", str(repo), "--steps", "10", "--out", str(tmp_path / "o")])
    assert "cannot resume): --overwrite to replace it" in capsys.readouterr().err
    bad = _checkout(tmp_path / "other", FAKE.replace("actions, _, _, _, _ =", "a =", 1))
    with pytest.raises(SystemExit):
        reference.main(["--authors-repo", str(bad), "--steps", "10", "--out", str(tmp_path / "p")])
    assert "found 4: this script knows the fix for commit 0a8e353 only" in capsys.readouterr().err


def test_reach_windows_counts_each_window_and_the_onset(tmp_path: Path, capsys) -> None:
    script = load_benchmark("reach_windows")
    folder = tmp_path / "run"
    folder.mkdir()
    # 1,000-step rows; 120 reaches in each of the windows ending at 21,000 and 22,000
    counts = [0] * 20 + [120, 240, 240, 241]
    pd.DataFrame(
        {
            "time/total_timesteps": [1000 * (i + 1) for i in range(24)],
            "continuing/goal_reaches": counts,
        }
    ).to_csv(folder / "progress.csv", index=False)
    assert script.main([str(folder), "--every", "10000"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[2:4] == ["| 0–10,000 | 0 |", "| 10,000–20,000 | 0 |"]
    # the first 20,000-step span with >= 200 reaches: (2,000, 22,000]
    assert out[-1] == "reaches to 24,000: 241; onset (the plan's rule): 2,000"
    assert script.main([str(folder), "--to", "20000"]) == 0
    assert (
        capsys.readouterr().out.splitlines()[-1].endswith("onset (the plan's rule): none by 20,000")
    )
    with pytest.raises(SystemExit):
        script.main([str(tmp_path), "--every", "10"])
    assert "has no progress.csv" in capsys.readouterr().err
