"""benchmarks/verdicts.py: the analysis plan's numbers worked by hand on hand-made run folders."""

from __future__ import annotations

import os
import re
import shlex
import shutil
from pathlib import Path
from types import ModuleType

import numpy as np
import pandas as pd
import pytest
import yaml
from benchmark_scripts import load_benchmark

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def verdicts() -> ModuleType:
    return load_benchmark("verdicts")


def _run(path: Path, seed: int, reaches_per_window: list[int], variance: float = 1.0) -> Path:
    """A run of 1,000-step windows with the given reaches per window (logged as a count)."""
    path.mkdir(parents=True)
    n = len(reaches_per_window)
    pd.DataFrame(
        {
            "time/total_timesteps": [1000 * (i + 1) for i in range(n)],
            "continuing/avg_reward": [r / 10 for r in reaches_per_window],
            "continuing/goal_reaches": list(np.cumsum(reaches_per_window)),
            "continuing/state_variance": [variance] * n,
        }
    ).to_csv(path / "progress.csv", index=False)
    (path / "config.yml").write_text(yaml.safe_dump({"algo": "x", "env": "X", "seed": seed}))
    return path


def test_permutation_p_enumerates_every_split_by_hand(verdicts: ModuleType) -> None:
    # 3 against 3: C(6, 3) = 20 splits; only the observed split and its mirror are as extreme
    assert verdicts.permutation_p([5, 6, 7], [1, 2, 3]) == pytest.approx(0.1)
    # [3, 1] against [2, 0]: difference 1; the 6 splits give |d| = 2, 0, 1, 1, 0, 2: 4 of 6 reach 1
    assert verdicts.permutation_p([3, 1], [2, 0]) == pytest.approx(4 / 6)
    # 5 against 5, separated: 2 of 252
    assert verdicts.permutation_p([10, 11, 12, 13, 14], [0, 1, 2, 3, 4]) == pytest.approx(2 / 252)


def test_permutation_p_samples_above_the_exact_limit(verdicts: ModuleType, monkeypatch) -> None:
    monkeypatch.setattr(verdicts, "EXACT_LIMIT", 2000)
    a, b = [10.0, 11, 12, 13, 14, 15, 16], [0.0, 1, 2, 3, 4, 5, 6]
    # C(14, 7) = 3432 > 2000 relabellings: sampled. Exact p = 2 / 3432 = 0.00058, so the 2000
    # random ones find the two extreme splits about once: p = (1 + count) / 2001, count small
    p = verdicts.permutation_p(a, b)
    assert 1 / 2001 <= p <= 6 / 2001
    assert verdicts.permutation_p(a, b) == p  # seeded


def test_holm_multiplies_by_the_remaining_count_and_carries_the_maximum(
    verdicts: ModuleType,
) -> None:
    adjusted = verdicts.holm({"P1": 0.3, "P2": 0.0079, "P3": 0.0476, "P4": 0.0476})
    assert adjusted["P2"] == pytest.approx(4 * 0.0079)
    assert adjusted["P3"] == pytest.approx(3 * 0.0476)
    assert adjusted["P4"] == pytest.approx(3 * 0.0476)  # 2 · 0.0476 < the running maximum
    assert adjusted["P1"] == pytest.approx(0.3)
    assert verdicts.holm({"a": 0.6, "b": 0.5}) == {"b": 1.0, "a": 1.0}


def test_fisher_on_learned_counts_by_hand(verdicts: ModuleType) -> None:
    # 5/5 against 0/5: one table as extreme each way, 2 / C(10, 5) = 2 / 252
    assert verdicts.fisher_p(5, 5, 0, 5) == pytest.approx(2 / 252)
    # 4/5 against 0/5: 4 learned of 10; all 4 in a: C(4, 4)·C(6, 1) = 6 of the C(10, 5) = 252
    # splits; the mirror (none in a) as likely: 12 / 252
    assert verdicts.fisher_p(4, 5, 0, 5) == pytest.approx(12 / 252)
    assert verdicts.fisher_p(2, 5, 2, 5) == pytest.approx(1.0)


def test_onset_reach_rate_and_learned_span(verdicts: ModuleType, tmp_path: Path) -> None:
    # windows 1..10; 100 reaches in each of windows 6 and 7 (steps 6000, 7000)
    run = verdicts.load_run(_run(tmp_path / "r", 0, [0, 1, 0, 0, 0, 100, 100, 0, 1, 2]))
    assert verdicts.onset(run, 10_000, 2000, 200) == 5000  # span (5000, 7000]
    assert verdicts.onset(run, 6000, 2000, 200) is None  # the span ends after T
    assert verdicts.onset(run, 10_000, 2000, 201) is None
    assert verdicts.onset(run, 10_000, 3000, 200) == 4000  # the first span of 3 windows
    # last 4,000 steps of 10,000: windows 7..10 hold 103 reaches -> 25.75 per 1,000
    assert verdicts.reach_rate(run, 10_000, 4000) == pytest.approx(25.75)
    assert verdicts.reach_rate(run, 7000, 100_000) == pytest.approx(1000 * 201 / 7000)
    assert verdicts.reach_count(run, 6500) == 101


def _plan(tmp_path: Path, tests: dict, family: list[str]) -> Path:
    plan = {
        "learned": {"span": 2000, "reaches": 20},
        "primary_window": 4000,
        "variance_steps": 4000,
        "family": family,
        "tests": tests,
        "references": {"resets": [str(tmp_path.relative_to(ROOT) / "ref" / "*")]},
    }
    path = tmp_path / "plan.yml"
    path.write_text(yaml.safe_dump(plan, allow_unicode=True))
    return path


def test_verdict_rows_and_words_by_hand(verdicts: ModuleType, capsys) -> None:
    base = ROOT / "runs" / f"test_verdicts_{os.getpid()}"  # globs are relative to the repository
    shutil.rmtree(base, ignore_errors=True)
    try:
        # arm a: 3 runs that learned (20 reaches in windows 5-6), b: 3 that did not
        for s in range(3):
            _run(base / "a" / f"seed_{s}", s, [0, 0, 0, 0, 10 + s, 10, 0, 0], variance=4.0 + s)
            _run(base / "b" / f"seed_{s}", s, [0, 1, 0, 0, 0, 0, 0, s], variance=1.0)
        # the reference: 1 of 3 learned, so tests naming it are not testable
        for s in range(3):
            _run(base / "ref" / f"seed_{s}", s, [0, 0, 0, 0, 20 if s == 0 else 0, 0, 0, 0])
        rel = base.relative_to(ROOT)
        arm = lambda name, sub: {"name": name, "runs": [f"{rel}/{sub}/seed_*"]}  # noqa: E731
        tests = {
            "L": {
                "claim": "a learns",
                "metric": "reach_rate",
                "steps": 8000,
                "reference": "a",
                "a": arm("A", "a"),
                "b": arm("B", "b"),
            },
            "V": {
                "claim": "a varies",
                "metric": "state_variance",
                "steps": 8000,
                "reference": "none",
                "a": arm("A", "a"),
                "b": arm("B", "b"),
            },
            "R": {
                "claim": "a recovers",
                "metric": "reach_rate",
                "steps": 8000,
                "reference": "resets",
                "a": arm("A", "a"),
                "b": arm("B", "b"),
            },
            "X": {
                "claim": "b learns",
                "metric": "reach_rate",
                "steps": 8000,
                "reference": "b",
                "a": arm("B", "b"),
                "b": arm("A", "a"),
            },
        }
        plan = _plan(base, tests, ["L", "V"])
        assert verdicts.main(["--plan", str(plan)]) == 0
        rows = {
            r.split(" | ")[0].strip("| "): r.split(" | ")
            for r in capsys.readouterr().out.splitlines()[2:]
        }
        # L: last 4,000 steps (windows 5-8): a = 20+s reaches -> (20, 21, 22)/4 = 5, 5.25, 5.5;
        # b = s reaches -> 0, 0.25, 0.5; difference 5.0; 2 of 20 splits as extreme: p = 0.1
        assert rows["L"][5] == "3/3, 0/3"
        assert rows["L"][6] == "5.250 ± 0.144"
        assert rows["L"][8] == "+5.000"
        assert rows["L"][9] == "0.1000"
        assert rows["L"][10] == "0.2000"  # Holm: 2 · 0.1, the smaller of the two
        assert rows["L"][11] == "0.1000"  # Fisher 3/3 against 0/3: 2 / 20
        assert rows["L"][12] == "consistent |"
        assert rows["V"][6] == "5.000 ± 0.577"
        assert rows["V"][10] == "0.2000"
        assert rows["V"][11] == "–"
        assert rows["V"][12] == "consistent |"
        assert rows["R"][10] == "–"  # secondary: no correction
        assert rows["R"][12] == "not testable (reference learned 1/3) |"
        assert rows["X"][12] == "not reproduced |"
        assert verdicts.main(["--plan", str(plan), "--seeds", "L"]) == 0
        table = capsys.readouterr().out.splitlines()
        assert table[2] == "| A | 0 | 4000 | 20 | 5.000 | 4.000 |"
        assert table[5] == "| B | 0 | – | 1 | 0.000 | 1.000 |"
        # the words of a primary test that passes Holm, and of one against the paper
        result = verdicts.evaluate(verdicts.load_plan(plan), "L")
        assert verdicts.verdict(result, 0.01) == "reproduced"
        flipped = verdicts.evaluate(verdicts.load_plan(plan), "X")
        assert verdicts.verdict(flipped, 0.01) == "contradicted"
        # a run that stopped before T
        tests["L"]["steps"] = 9000
        plan = _plan(base, tests, ["L"])
        with pytest.raises(SystemExit) as stop:
            verdicts.main(["--plan", str(plan), "--tests", "L"])
        assert stop.value.code == 2
        assert "stopped at step 8000, before 9000" in capsys.readouterr().err
    finally:
        shutil.rmtree(base, ignore_errors=True)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"colour": 1}, "unknown key 'colour'; accepted:"),
        (
            {
                "tests": {
                    "T": {
                        "claim": "c",
                        "metric": "reward",
                        "steps": 1,
                        "reference": "a",
                        "a": {},
                        "b": {},
                    }
                }
            },
            "unknown metric 'reward'; accepted: reach_rate, state_variance",
        ),
        ({"tests": {"T": {"claim": "c"}}}, "test T has no 'metric'"),
        ({"family": ["Q"], "tests": {}}, "family names 'Q', which is not a test"),
    ],
)
def test_a_bad_plan_stops_with_one_line(
    verdicts: ModuleType, tmp_path: Path, capsys, change, message
) -> None:
    plan = {
        "learned": {"span": 1, "reaches": 1},
        "primary_window": 1,
        "variance_steps": 1,
        "tests": {},
    }
    plan.update(change)
    path = tmp_path / "plan.yml"
    path.write_text(yaml.safe_dump(plan))
    with pytest.raises(SystemExit) as stop:
        verdicts.main(["--plan", str(path)])
    assert stop.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert message in err[-1]
    with pytest.raises(SystemExit):
        verdicts.main(["--seeds", "NOPE"])
    assert "unknown test 'NOPE'; the plan has: P1" in capsys.readouterr().err


def test_the_committed_plan_loads_and_its_family_is_p1_to_p4(verdicts: ModuleType) -> None:
    plan = verdicts.load_plan(verdicts.PLAN)
    assert plan["family"] == ["P1", "P2", "P3", "P4"]
    assert plan["learned"] == {"span": 20000, "reaches": 200}
    assert plan["primary_window"] == 100000
    assert plan["variance_steps"] == 200000


def test_benchmarks_md_verdict_tables_rebuild_from_the_committed_results(
    verdicts: ModuleType, capsys
) -> None:
    """Every table of benchmarks.md and the docs pages marked ``<!-- verdicts: ARGS -->`` is what
    ``python benchmarks/verdicts.py ARGS`` prints from the committed ``results/`` now."""
    pages = [ROOT / "benchmarks.md", *sorted((ROOT / "docs").rglob("*.md"))]
    pattern = r"<!-- verdicts:([^\n]*?) -->\n```text\n(.*?)```"
    blocks = [b for page in pages for b in re.findall(pattern, page.read_text(), re.S)]
    assert blocks, "no table marked <!-- verdicts: ARGS --> in benchmarks.md or docs/"
    for args, expected in blocks:
        assert verdicts.main(shlex.split(args)) == 0
        assert capsys.readouterr().out == expected, args


def test_a_comparison_prints_its_runs_and_is_no_test(verdicts: ModuleType, capsys) -> None:
    base = ROOT / "runs" / f"test_comparison_{os.getpid()}"
    shutil.rmtree(base, ignore_errors=True)
    try:
        _run(base / "a" / "seed_1", 1, [0, 0, 10, 10])  # 20 reaches in (2000, 4000]
        _run(base / "b" / "seed_0", 0, [0, 1, 0, 0])
        rel = base.relative_to(ROOT)
        entry = {
            "claim": "theirs against ours",
            "metric": "reach_rate",
            "steps": 4000,
            "reference": "none",
            "a": {"name": "theirs", "runs": [f"{rel}/a/seed_*"]},
            "b": {"name": "ours", "runs": [f"{rel}/b/seed_*"]},
        }
        plan = {
            "learned": {"span": 2000, "reaches": 20},
            "primary_window": 2000,
            "variance_steps": 4000,
            "family": [],
            "tests": {},
            "comparisons": {"R": entry},
        }
        path = base / "plan.yml"
        path.write_text(yaml.safe_dump(plan))
        assert verdicts.main(["--plan", str(path), "--seeds", "R"]) == 0
        rows = capsys.readouterr().out.splitlines()
        assert rows[2:] == [
            "| theirs | 1 | 2000 | 20 | 10.000 | 1.000 |",
            "| ours | 0 | – | 1 | 0.000 | 1.000 |",
        ]
        assert verdicts.main(["--plan", str(path)]) == 0  # the summary: tests only
        assert len(capsys.readouterr().out.splitlines()) == 2
    finally:
        shutil.rmtree(base, ignore_errors=True)
