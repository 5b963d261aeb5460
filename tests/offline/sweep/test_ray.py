"""The issue's test goal: the smallest study config, exactly as written, on a local Ray and on a
two-node Ray cluster that this test starts on this machine (and ends by its own processes' ids); a
second run reruns nothing; the report's numbers are the trials' own; a failing trial stops no other."""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

from offline.sweep.report import build_report

SMALLEST = """\
[train]
algo = "td3"
preset = "fast"
episodes = 40

[grid]
seed = [0, 1]

[evaluate]
suites = ["segments"]
"""
RACER = [sys.executable, "-c", "import sys; from onboard.cli import main; sys.exit(main())"]
RAY = str(Path(sys.executable).parent / "ray")


def racer(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([*RACER, *args], capture_output=True, text=True, timeout=timeout)


def results(out: Path) -> dict[int, dict]:
    """seed -> result.json of every done trial in `out`."""
    found = {}
    for path in sorted((out / "trials").glob("*/result.json")):
        result = json.loads(path.read_text())
        found[result["training"]["seed"]] = result | {"folder": path.parent}
    return found


@pytest.fixture(scope="module")
def config(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("study") / "smallest.toml"
    path.write_text(SMALLEST)
    return path


@pytest.fixture(scope="module")
def local_run(config):
    out = config.parent / "local"
    return out, racer("sweep", str(config), "--out", str(out))


def test_the_smallest_config_runs_as_written_on_a_local_ray(local_run):
    out, run = local_run
    assert run.returncode == 0, run.stderr
    assert "2 trials: 0 done before, 2 to run" in run.stderr
    assert "done=2, failed=0, running=0" in run.stderr  # the progress bar's last state
    assert sum("done in" in line for line in run.stderr.splitlines()) == 2
    found = results(out)
    assert sorted(found) == [0, 1]
    from onboard.control.policy import Policy

    for seed, result in found.items():
        assert result["training"]["algo"] == "td3" and result["training"]["episodes"] >= 40
        assert list(result["evaluation"]["suites"]) == ["segments"]
        policy = Policy(result["folder"] / "policy.onnx")
        assert int(policy.contract.metadata["training_seed"]) == seed
        assert (result["folder"] / "evaluation.md").read_text().startswith("Policy `policy.onnx` (td3)")


def test_a_second_run_reruns_nothing(local_run, config):
    out, _ = local_run
    before = {p: (p.stat().st_mtime_ns, p.read_bytes()) for p in out.glob("trials/*/*")}
    again = racer("sweep", str(config), "--out", str(out))
    assert again.returncode == 0, again.stderr
    assert "2 trials: 2 done before, 0 to run" in again.stderr
    assert {p: (p.stat().st_mtime_ns, p.read_bytes()) for p in out.glob("trials/*/*")} == before


def test_the_report_numbers_are_the_trials_own(local_run):
    out, _ = local_run
    report_json = out / "report.json"
    run = racer("sweep", "report", str(out), "--json", str(report_json))
    assert run.returncode == 0, run.stderr
    report = json.loads(report_json.read_text())
    found = results(out)
    scores = {}
    for row in report["trials"]:
        groups = found[row["seed"]]["evaluation"]["suites"]["segments"]["groups"]
        assert row["tasks"] == {f"segments: {label}": groups[label]["finish_pct"]
                                for label in ("no-noise track", "noise track")}
        assert (out / row["policy"]).is_file()
        scores[row["seed"]] = list(row["tasks"].values())
    (configuration,) = report["configurations"]
    assert configuration["done"] == 2 and configuration["seeds"] == [0, 1]
    assert configuration["mean"]["value"] == pytest.approx(np.mean(list(scores.values())))
    worst = min(scores, key=lambda s: np.mean(scores[s]))
    assert configuration["worst_seed"]["mean_finish_pct"] == pytest.approx(np.mean(scores[worst]))
    # 40 episodes are still the 200 warm-up episodes of random actions: the goals are missed, the
    # oval and stress goals were not evaluated (segments only)
    assert configuration["meet_goals"] == 0
    assert configuration["goals"]["oval, noise track: finish >= 95 % both ways from every start"] == {
        "met": 0, "missed": 0, "not evaluated": 2}
    assert f"| td3 fast | 2 of 2 | {configuration['iqm']['value']:.2f} [" in run.stdout


def test_a_failing_trial_is_reported_and_stops_no_other(tmp_path):
    config = tmp_path / "failing.toml"
    config.write_text('[train]\nalgo = "td3"\nepisodes = 40\n[grid]\ntracks = ["paper", "no-such-set-up"]\n'
                      '[evaluate]\nsuites = []\ntracks = ["0x5"]\nruns = 1\nnoise = "off"\n')
    run = racer("sweep", str(config), "--out", str(tmp_path / "out"), "--max-parallel", "1")
    assert run.returncode == 1
    failed = [line for line in run.stderr.splitlines() if " failed after " in line]
    assert len(failed) == 1 and "unknown training track set-up 'no-such-set-up'" in failed[0]
    assert "1 done now, 1 failed" in run.stdout
    (error,) = (tmp_path / "out" / "trials").glob("*/error.txt")
    assert error.read_text().startswith("ConfigError: unknown training track set-up")
    assert "Traceback" in error.read_text()
    assert not (error.parent / "result.json").exists()
    assert len(results(tmp_path / "out")) == 1
    report = build_report(tmp_path / "out")
    assert sorted(t["status"] for t in report["trials"]) == ["done", "failed"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_for(log: Path, text: str, process: subprocess.Popen, timeout: float = 120) -> None:
    deadline = time.monotonic() + timeout
    while text not in log.read_text():
        if process.poll() is not None or time.monotonic() > deadline:
            raise RuntimeError(f"ray start did not come up: {log.read_text()[-2000:]}")
        time.sleep(0.5)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """A head and a worker node of one CPU each on 127.0.0.1; its address. Each `ray start --block`
    leads a process group of its own, which the teardown ends (never `ray stop`: it ends every Ray of
    the machine's user)."""
    logs = tmp_path_factory.mktemp("cluster")
    temp_dir = tempfile.mkdtemp(prefix="rt", dir="/tmp")  # short: Ray's socket paths must stay short
    port = _free_port()
    env = os.environ | {"RAY_USAGE_STATS_ENABLED": "0"}
    common = ["--num-cpus=1", "--disable-usage-stats", "--block"]
    commands = {"head": [RAY, "start", "--head", f"--port={port}", "--include-dashboard=false",
                         f"--temp-dir={temp_dir}", *common],
                "worker": [RAY, "start", f"--address=127.0.0.1:{port}", *common]}
    processes = []
    try:
        for name, command in commands.items():
            with open(logs / f"{name}.log", "w") as log:
                processes.append(subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT, env=env,
                                                  start_new_session=True))
            _wait_for(logs / f"{name}.log", "Ray runtime started", processes[-1])
        yield f"127.0.0.1:{port}"
    finally:
        for process in reversed(processes):
            os.killpg(process.pid, signal.SIGTERM)
        for process in reversed(processes):
            try:
                process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                pass
            try:
                os.killpg(process.pid, signal.SIGKILL)  # whatever of the group is still draining
            except ProcessLookupError:
                pass
            process.wait()
        shutil.rmtree(temp_dir, ignore_errors=True)


def test_the_smallest_config_runs_on_a_two_node_cluster(cluster, config, local_run):
    out = config.parent / "cluster"
    run = racer("sweep", str(config), "--out", str(out), "--address", cluster)
    assert run.returncode == 0, run.stderr
    found = results(out)
    assert sorted(found) == [0, 1]
    assert len({r["ray_node"] for r in found.values()}) == 2  # one trial on each node
    local = results(local_run[0])
    for seed, result in found.items():  # training with a seed reproduces bit for bit, wherever it ran
        assert result["evaluation"] == local[seed]["evaluation"]
        policy = (result["folder"] / "policy.onnx").read_bytes()
        assert policy == (local[seed]["folder"] / "policy.onnx").read_bytes()
    again = racer("sweep", str(config), "--out", str(out), "--address", cluster)
    assert again.returncode == 0 and "2 trials: 2 done before, 0 to run" in again.stderr
