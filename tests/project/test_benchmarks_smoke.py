"""The benchmark scripts run and print their tables and last lines (tiny budgets, not timed)."""

from __future__ import annotations

import re

import pytest
import torch as th
from benchmark_scripts import load_benchmark as _load


def test_speed_prints_a_row_per_task_and_speedup_min_last(capsys) -> None:
    speed = _load("speed")
    argv = ["--steps", "4", "--repeats", "2", "--warmup", "1", "--learning-starts", "3"]
    result = speed.main([*argv, "--buffer-size", "500"])
    lines = capsys.readouterr().out.strip().splitlines()
    assert re.fullmatch(r"speedup_min=\d+\.\d{3}", lines[-1])
    assert float(lines[-1].split("=")[1]) == pytest.approx(result, abs=5e-4)
    assert "torch " in lines[0]
    assert "threads 1" in lines[0]
    rows = [line for line in lines if line.startswith("| Continuing")]
    assert [r.split("|")[1].strip() for r in rows] == list(speed.DEFAULT_ENVS)
    ratios = [float(r.split("|")[4]) for r in rows]
    assert min(ratios) == pytest.approx(result, abs=5e-3)


def _half_unit(number: str) -> float:
    """Half a unit in the last printed digit of ``number`` (the most its rounding moved it)."""
    number = number.strip()
    decimals = len(number.split(".")[1]) if "." in number else 0
    return 0.5 * 10.0**-decimals


def test_population_prints_a_row_per_k_and_aggregate_speedup_last(capsys) -> None:
    argv = ["--agents", "1", "2", "--steps", "2", "--sb3-steps", "2", "--warmup", "1"]
    result = _load("population").main([*argv, "--learning-starts", "5", "--threads", "1"])
    lines = capsys.readouterr().out.strip().splitlines()
    assert re.fullmatch(r"aggregate_speedup=\d+\.\d{3}", lines[-1])
    assert float(lines[-1].split("=")[1]) == pytest.approx(result, abs=5e-4)
    assert re.fullmatch(r"floor_fraction=\d+\.\d{3}", lines[-2])
    assert "GFLOP/s" in lines[0]
    assert "update 0.5" in lines[0]  # Reacher, 256×256, batch 256: ~0.57 GFLOP per update
    rows = [line.split("|")[1].strip() for line in lines if line.startswith("| ")]
    # one thread: the side-by-side arrangement is the same run, left out
    assert rows[2:] == [
        "SB3 SAC, 1 process x 1 thread",
        "population K=1",
        "population K=2",
    ]
    # without K=8 the largest K is the reference: its ratio to the baseline is the result
    ratios = next(line for line in lines if line.startswith("agent-steps/s ÷ baseline"))
    assert float(ratios.split("K=2 ")[1]) == pytest.approx(result, abs=5e-3)
    baseline_text = re.match(r"baseline=(\S+)", lines[-4]).group(1)  # type: ignore[union-attr]
    baseline = float(baseline_text)
    k2_text = next(line for line in lines if line.startswith("| population K=2")).split("|")[2]
    k2_rate = float(k2_text)
    # both figures are printed rounded: their ratio is the result within what rounding allows
    rel = _half_unit(k2_text) / k2_rate + _half_unit(baseline_text) / baseline + 1e-3
    assert k2_rate / baseline == pytest.approx(result, rel=rel)


# slow: four benchmark processes; the one-thread smoke test above runs the same script
@pytest.mark.slow
def test_population_on_two_threads_counts_the_better_arrangement_of_each(capsys) -> None:
    argv = ["--agents", "1", "--steps", "2", "--sb3-steps", "2", "--warmup", "1"]
    result = _load("population").main([*argv, "--learning-starts", "5", "--threads", "2"])
    lines = capsys.readouterr().out.strip().splitlines()
    rows = {
        line.split("|")[1].strip(): float(line.split("|")[2])
        for line in lines
        if line.startswith("| ") and line.split("|")[2].strip().replace(".", "").isdigit()
    }
    assert list(rows) == [
        "SB3 SAC, 1 process x 2 threads",
        "SB3 SAC, 2 processes x 1 thread",
        "population K=1",
        "population K=1, 2 processes x 1 thread (2 agents)",
    ]
    baseline = float(re.match(r"baseline=(\S+)", lines[-4]).group(1))  # type: ignore[union-attr]
    assert baseline == max(
        rows["SB3 SAC, 1 process x 2 threads"], rows["SB3 SAC, 2 processes x 1 thread"]
    )
    best = max(rows["population K=1"], rows["population K=1, 2 processes x 1 thread (2 agents)"])
    assert best / baseline == pytest.approx(result, rel=0.02)  # printed figures are rounded


@pytest.mark.skipif(th.cuda.is_available(), reason="this machine has a CUDA device")
def test_population_refuses_cuda_without_a_gpu_in_one_line(capsys) -> None:
    with pytest.raises(SystemExit) as exc:
        _load("population").parse_args(["--device", "cuda"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.endswith(
        "error: --device cuda: no CUDA device here (torch.cuda.is_available() is False)"
    )


def test_speed_refuses_a_bad_budget() -> None:
    with pytest.raises(SystemExit):
        _load("speed").parse_args(["--steps", "0"])


def test_memory_prints_both_buffers_and_buffer_gb_last(capsys) -> None:
    result = _load("memory").main(["--size", "3000", "--in-process"])
    lines = capsys.readouterr().out.strip().splitlines()
    assert re.fullmatch(r"buffer_gb=\d+\.\d{3}", lines[-1])
    assert float(lines[-1].split("=")[1]) == pytest.approx(result, abs=5e-4)
    table = {line.split("|")[1].strip(): line for line in lines if line.startswith("| ")}
    assert {"SB3 ReplayBuffer", "CompactReplayBuffer"} <= set(table)
    sb3_gb = float(table["SB3 ReplayBuffer"].split("|")[4])
    # Only the format is checked here: at 3000 transitions the peak-RSS difference is a few MB,
    # which the allocator can serve from memory that earlier tests of the same run left mapped
    # (seen in CI: both 0.0). The 1e6 comparison is benchmarks.md's, run by hand.
    assert sb3_gb >= 0.0
    assert result >= 0.0


def test_two_thread_experiment_prints_three_rows_and_the_same_update(capsys) -> None:
    result = _load("two_thread_update").main(["--updates", "1", "--repeats", "1"])
    lines = capsys.readouterr().out.strip().splitlines()
    rows = [
        line.split("|")[1].strip() for line in lines if line.startswith("| ") and "ms" not in line
    ]
    assert rows[1:] == list(result)  # the first row is the table's "---" line
    assert list(result) == ["serial, 1 thread", "serial, 2 threads", "two-thread step (1 + 1)"]
    diff = re.fullmatch(r"max_parameter_difference=(\S+)", lines[-1])
    assert diff is not None
    assert float(diff.group(1)) < 1e-5  # the two-thread step is the same update


@pytest.mark.slow  # compiles three functions (seconds to a minute)
def test_compile_experiment_prints_both_rows_and_the_same_update(capsys) -> None:
    result = _load("compile_update").main(["--updates", "1", "--repeats", "1", "--threads", "1"])
    lines = capsys.readouterr().out.strip().splitlines()
    assert list(result) == ["eager", "torch.compile"]
    assert re.search(r"compile_s=\d+\.\d", lines[0])
    diff = re.fullmatch(r"max_parameter_difference=(\S+)", lines[-1])
    assert diff is not None
    assert float(diff.group(1)) < 1e-4  # the compiled step is the same update up to rounding


def test_population_turns_time_the_better_arrangements_again_and_take_the_median(capsys) -> None:
    argv = ["--agents", "2", "--steps", "2", "--sb3-steps", "2", "--warmup", "1", "--turns", "3"]
    result = _load("population").main([*argv, "--learning-starts", "5", "--threads", "1"])
    lines = capsys.readouterr().out.strip().splitlines()
    turns = [line for line in lines if line.startswith("turn ")]
    assert [t.split(":")[0] for t in turns] == ["turn 1", "turn 2", "turn 3"]
    ratios = []
    for t in turns:  # "turn i: <population> ÷ <SB3> = <ratio>"
        texts = re.findall(r"\d+\.\d+", t.split(":", 1)[1])
        rate, sb3_rate, ratio = map(float, texts)
        # the printed figures agree, within what their rounding allows
        rel = _half_unit(texts[0]) / rate + _half_unit(texts[1]) / sb3_rate + 5e-4 / ratio
        assert rate / sb3_rate == pytest.approx(ratio, rel=rel)
        ratios.append(ratio)
    assert (
        lines[-2]
        == "aggregate_speedup per turn: " + ", ".join(f"{r:.3f}" for r in ratios) + " (median)"
    )
    assert result == pytest.approx(sorted(ratios)[1], abs=5e-4)  # the median, not the table's
    assert lines[-1] == f"aggregate_speedup={result:.3f}"


def test_population_variants_prints_three_rows_per_k_and_the_same_function(capsys) -> None:
    bench = _load("population_variants")
    argv = ["--agents", "1", "2", "--rounds", "1", "--updates", "1", "--threads", "1"]
    result = bench.main(argv)
    lines = capsys.readouterr().out.strip().splitlines()
    assert "GFLOP/s" in lines[0]
    rows = [line.split("|") for line in lines if re.match(r"\| \d+ \|", line)]
    assert [(int(r[1]), r[2].strip()) for r in rows] == [
        (k, name) for k in (1, 2) for name in bench.VARIANTS
    ]
    for r in rows:  # each printed ratio is the result's, and the committed one is 1
        assert float(r[5]) == pytest.approx(result[int(r[1])][r[2].strip()], abs=5e-4)
    assert all(result[k]["committed"] == 1.0 for k in (1, 2))
    diff = re.fullmatch(r"max_relative_difference=(\S+)", lines[-1])
    assert diff is not None
    assert float(diff.group(1)) < 1e-5  # the oriented products are the same function


@pytest.mark.parametrize(
    ("script", "argv", "message"),
    [
        ("speed", ["--envs", "NoSuchTask-noreset"], "unknown task 'NoSuchTask-noreset'"),
        ("population", ["--env", "Reacher"], "unknown task 'Reacher'"),
        ("population", ["--agents", "0"], "expected a positive integer, got 0"),
        ("population", ["--turns", "0"], "expected a positive integer, got 0"),
        ("profile_update", ["--env", "Reacher"], "unknown task 'Reacher'"),
        ("two_thread_update", ["--updates", "0"], "expected a positive integer, got 0"),
        ("compile_update", ["--repeats", "x"], "expected a positive integer, got 'x'"),
        ("population_variants", ["--rounds", "0"], "expected a positive integer, got 0"),
        ("population_variants", ["--env", "Reacher"], "unknown task 'Reacher'"),
    ],
)
def test_bad_arguments_stop_with_one_line_and_exit_2(script, argv, message, capsys) -> None:
    with pytest.raises(SystemExit) as stop:
        _load(script).main(argv)
    assert stop.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert message in err[-1]
    assert not any("Traceback" in line for line in err)


def test_update_costs_prints_each_measurement(capsys) -> None:
    argv = ["--updates", "1", "--collect-steps", "5", "--matmul-calls", "3", "--threads", "1"]
    result = _load("update_costs").main(argv)
    out = capsys.readouterr().out
    assert "threads=1" in out.splitlines()[0]
    for key in ("matmul256", "matmul1024", "profile", "adam", "mode", "collect", "rnd"):
        assert key in result
    ms, gflops = result["matmul256"]
    assert gflops == pytest.approx(2 * 256**3 / (ms / 1e3) / 1e9)  # the two columns agree
    prof = result["profile"]
    assert prof["ops_per_update"] > 100  # a SAC update is hundreds of operations
    assert prof["matmul_ms"] > 0
    assert prof["other_ms"] > 0
    assert set(result["collect"]) == {"SAC", "ContinuingSAC"}
    assert all(us > 0 for us in result["mode"])
    assert "mode switch: SB3's set_training_mode" in out
    rnd = result["rnd"]
    assert set(rnd) == {
        "predictor_quarter_ms", "predictor_whole_ms", "update_rnd_ms", "update_plain_ms"
    }  # fmt: skip
    assert all(ms > 0 for ms in rnd.values())
    assert "masked quarter" in out.splitlines()[-1]


def test_speed_adds_sbx_as_a_third_column_where_it_is_installed(capsys) -> None:
    pytest.importorskip("sbx")  # the optional `bench` extra
    speed = _load("speed")
    argv = ["--steps", "4", "--repeats", "1", "--warmup", "1", "--learning-starts", "3"]
    speed.main([*argv, "--buffer-size", "500", "--envs", "ContinuingReacher-noreset"])
    lines = capsys.readouterr().out.strip().splitlines()
    header = next(line for line in lines if line.startswith("| task"))
    assert header.rstrip().endswith("| SBX SAC steps/s | SBX ratio |")
    cells = next(line for line in lines if line.startswith("| Continuing")).split("|")
    sac, sbx, ratio = float(cells[2]), float(cells[7]), float(cells[8])
    assert sbx / sac == pytest.approx(ratio, abs=0.01 + 0.05 * sbx / sac)  # printed rounded
