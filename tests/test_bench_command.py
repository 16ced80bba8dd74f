"""The benchmark command (`quadgym-bench`) as a user runs it: its CSV, its bad input, its live pacing."""

from __future__ import annotations

import csv
import subprocess
import time

NAME = 'arc, "windy" one'


def test_a_scenario_name_with_commas_and_quotes_reads_back_with_python_s_csv(binaries, tmp_path) -> None:  # type: ignore[no-untyped-def]
    scenario = tmp_path / "windy.toml"
    scenario.write_text('name = "arc, \\"windy\\" one"\nduration_secs = 6.0\n')
    done = subprocess.run(
        [binaries["bench"], "--scenario", str(scenario), "--controller", "pid", "--no-plots", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    with open(tmp_path / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 1
    row = rows[0]
    assert row["scenario"] == NAME
    assert row["controller"] == "pid"
    assert row["plant_mass_kg"] == "1.5"
    assert float(row["rmse_x_m"]) >= 0.0  # the columns after the name are where the header says


def test_a_scenario_name_that_would_leave_the_output_folder_is_refused(binaries, tmp_path) -> None:  # type: ignore[no-untyped-def]
    scenario = tmp_path / "escape.toml"
    scenario.write_text('name = "../../escaped"\nduration_secs = 6.0\n')
    done = subprocess.run(
        [binaries["bench"], "--scenario", str(scenario), "--no-plots", "--out", str(tmp_path / "out")],
        capture_output=True,
        text=True,
    )
    assert done.returncode != 0
    assert "name" in done.stderr and "'/'" in done.stderr, done.stderr
    assert not (tmp_path.parent / "escaped.toml").exists()


def test_realtime_pacing_makes_the_live_run_last_its_simulated_time(binaries, tmp_path) -> None:  # type: ignore[no-untyped-def]
    # A 2 s hover at 4x real time lasts at least 0.5 s of wall time; unpaced it takes a few milliseconds.
    scenario = tmp_path / "short.toml"
    scenario.write_text(
        'name = "short"\nduration_secs = 2.0\n[reference]\ntype = "hover"\nposition_in_world_m = [0.0, 0.0, 0.0]\n'
    )
    args = [binaries["bench"], "--scenario", str(scenario), "--controller", "pid", "--no-plots", "--out"]
    t0 = time.perf_counter()
    done = subprocess.run(
        [*args, str(tmp_path / "paced"), "--foxglove-ws", "127.0.0.1:0", "--realtime", "4"],
        capture_output=True,
        text=True,
    )
    paced = time.perf_counter() - t0
    assert done.returncode == 0, done.stderr
    assert paced >= 0.5, paced
    assert "paced at 4x real time" in done.stderr, done.stderr


def test_realtime_without_a_live_sink_is_refused(binaries, tmp_path) -> None:  # type: ignore[no-untyped-def]
    done = subprocess.run(
        [binaries["bench"], "--no-plots", "--out", str(tmp_path), "--realtime", "1"],
        capture_output=True,
        text=True,
    )
    assert done.returncode != 0
    assert "--realtime" in done.stderr and "--foxglove-ws" in done.stderr, done.stderr
