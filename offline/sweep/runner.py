"""The trials of a study on Ray: a local Ray by default, or an existing cluster given its address.

Each trial is one Ray task (`num_cpus` 1 by default) that trains, exports and evaluates in a temporary
folder of the node it runs on and returns its results, its log and the policy files as bytes; the
driver writes them into OUT/trials/<trial id>/, so the results reach OUT even when the trial ran on
another machine. A trial is done when its result.json exists (written last, atomically): running the
same study again skips every done trial. A failed trial leaves error.txt (and log.txt) in its folder,
is reported in one line, does not stop the others, and runs again next time.

    OUT/study.toml              the config of the last run
    OUT/trials/<id>/trial.json  what the trial runs (written before it runs)
    OUT/trials/<id>/result.json training summary and evaluation (the mark of a done trial)
    OUT/trials/<id>/policy.onnx, policy.pt, rewards.csv, evaluation.md, log.txt  or  error.txt
"""

from __future__ import annotations

import json
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from offline.sweep.study import Study, Trial, condition_of
from onboard.errors import ConfigError

RESULT_FILE = "result.json"
ERROR_FILE = "error.txt"
OBJECT_STORE_BYTES = 256 * 1024**2  # a local Ray's shared memory: results and policies are small


def write_atomic(path: Path, content: bytes | str) -> None:
    """Write to a temporary file beside `path`, then rename: a reader sees all of it or nothing."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(content.encode() if isinstance(content, str) else content)
    os.replace(tmp, path)


def _write_if_changed(path: Path, text: str) -> None:
    """A done study run again leaves its files as they are."""
    if not path.is_file() or path.read_text() != text:
        write_atomic(path, text)


def trial_dir(out: Path, trial: Trial) -> Path:
    return Path(out) / "trials" / trial.trial_id


def is_done(out: Path, trial: Trial) -> bool:
    path = trial_dir(out, trial) / RESULT_FILE
    try:
        return json.loads(path.read_text()).get("trial") == trial.trial_id
    except (OSError, ValueError):
        return False


def run_trial(spec: dict) -> dict:
    """One trial, on whichever node Ray chose: {result, files (name -> bytes), log} or {error, log}."""
    import contextlib
    import io
    import socket
    import tempfile
    import traceback

    log = io.StringIO()
    started = time.monotonic()
    try:
        with tempfile.TemporaryDirectory(prefix="racer-trial-") as tmp, contextlib.redirect_stdout(log), \
                contextlib.redirect_stderr(log):
            result, files = _train_export_evaluate(spec, Path(tmp))
    except Exception as exc:  # any failure of the trial is its result; the study goes on
        return {"error": f"{type(exc).__name__}: {exc}".splitlines()[0],
                "log": log.getvalue() + traceback.format_exc()}
    result |= {"trial": spec["trial"], "node": socket.gethostname(), "ray_node": _ray_node(),
               "elapsed_s": round(time.monotonic() - started, 1)}
    return {"result": result, "files": files, "log": log.getvalue()}


def _ray_node() -> str | None:
    """The Ray node id the trial ran on (several nodes may share a host name)."""
    try:
        import ray

        return ray.get_runtime_context().get_node_id() if ray.is_initialized() else None
    except ImportError:
        return None


def _train_export_evaluate(spec: dict, tmp: Path) -> tuple[dict, dict]:
    from offline.learning.agents.common import VALIDATE_EVERY_EPISODES
    from offline.learning.evaluate import evaluate, markdown
    from offline.learning.export import export_checkpoint
    from offline.learning.train import train

    t, ev = spec["train"], spec["evaluate"]
    overrides = {k: tuple(v) if isinstance(v, list) else v for k, v in t["overrides"].items()}
    if t["select"] is not None:
        overrides.setdefault("validate_every", VALIDATE_EVERY_EPISODES if t["select"] == "validation" else 0)
    checkpoint = train(t["algo"], preset=t["preset"], noise=t["noise"], episodes=t["episodes"],
                       seed=t["seed"], out=tmp / "train", progress=False, overrides=overrides,
                       conditions=t.get("conditions", "ideal"))
    policy = export_checkpoint(tmp / "train" / "checkpoint.pt", tmp / "policy.onnx")
    evaluation = evaluate(str(policy), suites=ev["suites"], tracks=ev["tracks"], noise=ev["noise"],
                          condition=condition_of(ev), runs=ev["runs"], seed=ev["seed"],
                          max_steps=ev["max_steps"], conditions=ev.get("conditions", "ideal"))
    evaluation["policy"] = "policy.onnx"
    training = {k: checkpoint[k] for k in ("algo", "preset", "noise", "seed", "episodes", "total_env_steps",
                                          "wall_time_s", "cpu_time_s", "software_version")}
    training["conditions"] = checkpoint.get("conditions", "ideal")
    training["selection"] = checkpoint["selection"]  # the chosen episode, its scores, every validation
    files = {"policy.onnx": policy.read_bytes(), "policy.pt": (tmp / "train" / "policy.pt").read_bytes(),
             "rewards.csv": (tmp / "train" / "rewards.csv").read_bytes(),
             "evaluation.md": (markdown(evaluation) + "\n").encode()}
    return {"training": training, "evaluation": evaluation}, files


def record(out: Path, trial: Trial, payload: dict) -> str | None:
    """Write a finished task's files into the trial's folder; the error line of a failed one, else None."""
    folder = trial_dir(out, trial)
    write_atomic(folder / "log.txt", payload.get("log", ""))
    if "error" in payload:
        write_atomic(folder / ERROR_FILE, payload["error"] + "\n\n" + payload.get("log", ""))
        return payload["error"]
    for name, content in payload["files"].items():
        write_atomic(folder / name, content)
    (folder / ERROR_FILE).unlink(missing_ok=True)
    write_atomic(folder / RESULT_FILE, json.dumps(payload["result"], indent=1) + "\n")
    return None


@dataclass
class Outcome:
    trials: int
    done_before: int
    done: int = 0
    failed: int = 0


def _check_reachable(address: str, timeout_s: float = 5.0) -> None:
    """A HOST:PORT address where nothing listens fails in seconds (Ray itself would wait minutes)."""
    import socket

    host, _, port = address.rpartition(":")
    if not host or not port.isdigit() or "://" in address:
        return  # "auto", a ray:// client address: Ray's own checks
    try:
        socket.create_connection((host, int(port)), timeout=timeout_s).close()
    except OSError as exc:
        raise ConfigError(f"--address {address}: no Ray cluster there ({exc.strerror or exc})") from None


def connect(address: str | None, num_cpus: int | None = None):
    """ray, connected: to the cluster at `address`, or to a new local Ray of this machine's CPUs."""
    if address is not None:
        _check_reachable(address)
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")  # no usage reports leave the machine
    import ray

    options = dict(log_to_driver=False, logging_level="WARNING", configure_logging=True)
    if address is None:
        # "local" starts a Ray of its own even when another one runs on this machine
        ray.init(address="local", num_cpus=num_cpus or os.cpu_count(), include_dashboard=False,
                 object_store_memory=OBJECT_STORE_BYTES, **options)
    else:
        try:
            ray.init(address=address, **options)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            raise ConfigError(f"--address {address}: no Ray cluster there ({exc})".splitlines()[0]) from None
    return ray


def run_study(study: Study, out: str | Path, *, address: str | None = None, max_parallel: int | None = None,
              cpus_per_trial: float = 1, progress: bool = True) -> Outcome:
    """Run every trial of `study` that is not done; one line per finished or failed trial on stderr."""
    from tqdm import tqdm

    out = Path(out)
    trials = study.trials()
    _write_if_changed(out / "study.toml", study.text)
    for trial in trials:
        _write_if_changed(trial_dir(out, trial) / "trial.json", json.dumps(trial.spec(), indent=1) + "\n")
    todo = [t for t in trials if not is_done(out, t)]
    outcome = Outcome(len(trials), len(trials) - len(todo))
    def say(line: str) -> None:  # above the progress bar, on stderr as the bar
        tqdm.write(line, file=sys.stderr)

    say(f"{len(trials)} trials: {outcome.done_before} done before, {len(todo)} to run")
    if not todo:
        return outcome
    ray = connect(address)
    try:
        limit = max_parallel or max(1, int(ray.cluster_resources().get("CPU", 1) // cpus_per_trial))
        with tqdm(total=len(trials), initial=outcome.done_before, unit="trial", disable=not progress,
                  file=sys.stderr, dynamic_ncols=True) as bar:
            remote = ray.remote(num_cpus=cpus_per_trial)(run_trial)
            _schedule(ray, remote, out, todo, limit, outcome, bar, say)
    finally:
        ray.shutdown()
    return outcome


def _schedule(ray, remote, out: Path, todo: list[Trial], limit: int, outcome: Outcome, bar, say) -> None:
    """Keep `limit` trials submitted until all are recorded; the bar counts done, running and failed."""
    pending: dict = {}  # Ray object ref -> (trial, submission time)
    while todo or pending:
        while todo and len(pending) < limit:
            trial = todo.pop(0)
            pending[remote.remote(trial.spec())] = (trial, time.monotonic())
        bar.set_postfix(done=outcome.done_before + outcome.done, running=len(pending), failed=outcome.failed)
        ready, _ = ray.wait(list(pending), num_returns=1)
        for ref in ready:
            trial, submitted = pending.pop(ref)
            try:
                payload = ray.get(ref)
            except Exception as exc:  # the task's node or worker died: Ray's error is the trial's
                payload = {"error": f"{type(exc).__name__}: {exc}".splitlines()[0], "log": str(exc)}
            error = record(out, trial, payload)
            outcome.failed += error is not None
            outcome.done += error is None
            bar.update(error is None)
            seconds = time.monotonic() - submitted
            say(f"trial {trial.trial_id} failed after {seconds:.0f} s: {error}" if error else
                f"trial {trial.trial_id} done in {seconds:.0f} s on {payload['result']['node']}")
    bar.set_postfix(done=outcome.done_before + outcome.done, running=0, failed=outcome.failed)
