"""Results under the named world conditions (docs/conditions.md), regenerated in one command.

    python benches/results_by_condition.py [--jobs N] [--only TEXT ...] [--skip TEXT ...] [--force]
                                           [--list] [--summary-only] [--out DIR] [--logs DIR]

Runs, each as its own `racer` process, and writes one JSON and one markdown file per run into
docs/results/conditions/ (DIR):

- ``sim-POLICY-COND``: ``racer evaluate POLICY --suite all --conditions COND`` (segments, ovals from
  every start in both directions, stress rows; track noise off and on), COND in ideal, lab, dim, bright;
- ``sil-POLICY-COND-WORLD``: ``racer sil POLICY`` on the paper's real-world protocol (left, straight and
  right from L, C and R, 10 runs each, track noise) under lab, dim and bright, in the fast world and
  (pursuit and td3) in the MuJoCo world (MUJOCO_GL=egl), with ``--compare-sim``: the simulator on the
  same policy, tracks, starts and conditions beside it;
- ``scan-sim-POLICY-lab-xS`` and ``scan-sil-POLICY-lab-xS``: the speed scan under lab (``--speed-scale
  S``; the paper's robot ran at 0.5) for td3, pursuit and td3_paper: segments and ovals in the
  simulator, the protocol with 3 runs per track and start in the fast world;
- ``summary.md``: the headline tables, with the paper's figures beside them.

POLICY: ``pursuit``, every models/*.onnx, and ``td3_paper`` (models/td3_paper's 500-episode checkpoint of
the paper's preset, exported to LOGS/td3_paper.onnx: not a shipped model). Resumable per file: a file is
skipped when it exists and was made from the same policy file (its sha256 is recorded), so replacing
models/*.onnx and running again redoes exactly the files of the changed models. Each file records its
command, wall time and the machine's load average. Runs in priority order (td3 and pursuit first).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RACER = [sys.executable, "-c", "import sys; from onboard.cli import main; sys.exit(main())"]
NAMED = ("lab", "dim", "bright")
SCALES = (0.5, 0.75, 1.0, 1.5, 2.0)  # the simulator's scan
SIL_SCALES = (0.5, 0.75, 1.5)  # the software in the loop's scan (scale 1 is the protocol itself)
PROTOCOL = ["--track", "left", "--track", "straight", "--track", "right", "--start", "LCR", "--noise"]
PAPER_NAMES = {"td3": "TD3", "td3_noise": "TD3 Noise", "dqn": "DQN", "dqn_noise": "DQN Noise",
               "td3_paper": "TD3"}
# The paper's real-world segments (Table: success rate on real-world racing segments), at half the
# simulated speed: Finish % left, straight, right, total; AVG Distance % the same.
PAPER_REAL = {
    "DQN": ((3.33, 56.67, 0.0, 20.0), (55.33, 87.56, 51.33, 64.74)),
    "DQN Noise": ((10.0, 63.33, 3.33, 25.55), (56.44, 88.22, 54.22, 66.29)),
    "TD3": ((60.0, 76.67, 30.0, 55.56), (90.88, 88.89, 64.44, 81.40)),
    "TD3 Noise": ((33.33, 80.0, 13.33, 42.22), (80.0, 95.78, 58.22, 78.0)),
}
# The paper's simulated tables (Gazebo): segments Finish % no-noise / noise; oval total Finish %.
PAPER_SIM = {
    "DQN": ((37.28, 33.14), (2.78, 3.89)), "DQN Noise": ((59.76, 60.95), (12.22, 9.44)),
    "TD3": ((68.64, 72.19), (31.67, 28.89)), "TD3 Noise": ((70.41, 61.54), (41.11, 37.22)),
}


@dataclass
class Job:
    name: str
    policy: str  # the policy's name: pursuit, td3, ...
    argv: list[str]  # racer's arguments
    kind: str  # sim | sil
    meta: dict = field(default_factory=dict)


def policies(logs: Path) -> dict[str, str]:
    """Policy name -> what racer takes (pursuit, a file)."""
    found = {"pursuit": "pursuit"}
    found |= {p.stem: str(p.relative_to(ROOT)) for p in sorted((ROOT / "models").glob("*.onnx"))}
    if (ROOT / "models" / "td3_paper" / "policy.pt").is_file():
        found["td3_paper"] = str(logs / "td3_paper.onnx")
    return found


def jobs(pols: dict[str, str], logs: Path, sil_runs: int = 10, mujoco_runs: int = 10) -> list[Job]:
    """Every run, in priority order: the goals' policies first, the MuJoCo world after the fast one;
    sil_runs and mujoco_runs per track and start in the protocol (the paper's: 10)."""
    first = [p for p in ("td3", "pursuit") if p in pols]  # the goals' policies
    paper = [p for p in ("td3_paper",) if p in pols]  # the paper's preset: the one that turns sharply
    rest = [p for p in pols if p not in first + paper]
    out: list[Job] = []

    def sim(policy, cond, suites="all", scale=1.0, prefix="sim"):
        name = f"{prefix}-{policy}-{cond}" + (f"-x{scale:g}" if prefix == "scan-sim" else "")
        argv = ["evaluate", pols[policy], "--suite", suites, "--conditions", cond]
        if scale != 1.0:
            argv += ["--speed-scale", f"{scale:g}"]
        out.append(Job(name, policy, argv, "sim", {"conditions": cond, "speed_scale": scale}))

    def sil(policy, cond, world="fast", runs=sil_runs, scale=1.0, prefix="sil"):
        name = f"{prefix}-{policy}-{cond}" + (f"-x{scale:g}" if prefix == "scan-sil" else f"-{world}")
        argv = ["sil", pols[policy], *PROTOCOL, "--runs", str(runs), "--conditions", cond, "--world", world,
                "--compare-sim", "--quiet", "--out", str(logs / name)]
        if scale != 1.0:
            argv += ["--speed-scale", f"{scale:g}"]
        out.append(Job(name, policy, argv, "sil", {"conditions": cond, "world": world, "runs": runs,
                                                   "speed_scale": scale}))

    for p in first:
        for c in NAMED:
            sil(p, c)
    for p in first + paper:
        for c in NAMED:
            sim(p, c)
    for p in first + paper:
        for s in SCALES:
            if s != 1.0:
                sim(p, "lab", "segments,oval", s, "scan-sim")
        for s in SIL_SCALES:
            sil(p, "lab", runs=3, scale=s, prefix="scan-sil")
    for p in first:
        for c in NAMED:
            sil(p, c, "mujoco", mujoco_runs)
    for p in rest:
        for c in NAMED:
            sim(p, c)
    for p in paper + rest:
        for c in NAMED:
            sil(p, c)
    for p in [*first, *paper, *rest]:
        sim(p, "ideal")
    return out


def sha256(path: str) -> str | None:
    p = ROOT / path
    return hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else None


def source_of(policy: str, pols: dict[str, str]) -> str:
    """The file a policy's results depend on (td3_paper: its checkpoint, not the exported copy)."""
    return "models/td3_paper/policy.pt" if policy == "td3_paper" else pols[policy]


def up_to_date(out: Path, job: Job, digest: str | None) -> bool:
    path = out / f"{job.name}.json"
    if not path.is_file():
        return False
    try:
        made = json.loads(path.read_text())["generated"]
    except (ValueError, KeyError):
        return False
    return made.get("policy_sha256") == digest and made.get("argv") == job.argv


def run_job(job: Job, out: Path, digest: str | None) -> float:
    """One run; its results (with what made them) to OUT/NAME.json and .md. Returns wall s."""
    load0, t0 = os.getloadavg(), time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        if job.kind == "sim":
            racer(job, [*job.argv, "--json", f"{tmp}/r.json", "--markdown", f"{tmp}/r.md"])
            result, text = json.loads(Path(f"{tmp}/r.json").read_text()), Path(f"{tmp}/r.md").read_text()
            wall = time.perf_counter() - t0
        else:
            load0, wall, stdout = race_in_sil(job)
            result, text = sil_result(job, stdout)
    generated = {"argv": job.argv, "policy_sha256": digest, "commit": commit(), "wall_s": round(wall, 1),
                 "load_average_start": [round(v, 2) for v in load0],
                 "load_average_end": [round(v, 2) for v in os.getloadavg()],
                 "finished_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    result = {"generated": generated, **job.meta, **result}
    (out / f"{job.name}.md").write_text(f"`racer {' '.join(job.argv)}` ({wall:.0f} s wall)\n\n{text}")
    tmp_json = out / f"{job.name}.json.tmp"
    tmp_json.write_text(json.dumps(result, indent=2) + "\n")
    tmp_json.replace(out / f"{job.name}.json")  # the file appears whole, so an interrupted run is redone
    return wall


def racer(job: Job, argv: list[str]) -> str:
    """`racer ARGV` in its own process from the checkout; its stdout. A failure raises RuntimeError."""
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    done = subprocess.run([*RACER, *argv], cwd=ROOT, env=env, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"{job.name}: racer {' '.join(argv)} failed: {done.stderr.strip()[-400:]}")
    return done.stdout


def race_in_sil(job: Job) -> tuple[tuple, float, str]:
    """`racer sil ... --compare-sim` in two steps, so that a failure of the simulator's side keeps the
    software in the loop's runs: racer sil without --compare-sim (recorded in LOGS/NAME/step1.json and
    skipped when that holds the same command), then the comparison on its sil-summary.json
    (offline/sil/compare.py, as --compare-sim runs it). Returns (load at start, wall s, stdout)."""
    logs = Path(job.argv[job.argv.index("--out") + 1])
    step1 = logs / "step1.json"
    done = json.loads(step1.read_text()) if step1.is_file() else {}
    digest = sha256(job.argv[1])  # the policy file: the same command on a replaced file runs again
    same = (done.get("argv"), done.get("policy_sha256")) == (job.argv, digest)
    if not same or not (logs / "sil-summary.json").is_file():
        shutil.rmtree(logs, ignore_errors=True)  # the run's own field logs only (racer sil adds to --out)
        load0, t0 = os.getloadavg(), time.perf_counter()
        stdout = racer(job, [a for a in job.argv if a != "--compare-sim"])
        done = {"argv": job.argv, "policy_sha256": digest, "wall_s": time.perf_counter() - t0,
                "load_average_start": load0, "stdout": stdout}
        step1.write_text(json.dumps(done) + "\n")
    t0 = time.perf_counter()
    second = [sys.executable, __file__, "--compare-in", str(logs), "--argv", json.dumps(job.argv)]
    comparison = subprocess.run(second, cwd=ROOT, capture_output=True, text=True)
    if comparison.returncode != 0:
        raise RuntimeError(f"{job.name}: the simulator's side failed: {comparison.stderr.strip()[-400:]}")
    wall = done["wall_s"] + time.perf_counter() - t0
    return tuple(done["load_average_start"]), wall, done["stdout"] + "\n" + comparison.stdout


def compare_in(logs: Path, argv: list[str]) -> None:
    """The simulator on the episodes of LOGS/sil-summary.json, as `racer sil ARGV --compare-sim` runs it:
    LOGS/sim-comparison.json and its table on stdout."""
    from types import SimpleNamespace

    from offline.sil.compare import compare_with_simulator, comparison_table
    from offline.sil.laps import finish_rule_for
    from offline.tools import report
    from onboard.control.policy import load_policy

    runs = json.loads((logs / "sil-summary.json").read_text())
    results = [SimpleNamespace(spec=r["spec"], start=r["start"], finished=r["finished"],
                               progress=r["progress"], log_path=Path(r["log"]) if r["log"] else None,
                               lap_time_s=r.get("lap_time_s"))
               for r in runs]

    def option(name: str, default: str | None) -> str | None:
        return argv[argv.index(name) + 1] if name in argv else default

    # The simulator drives to the SIL runs' own finish line: a racing policy's by default, as racer sil.
    finish = finish_rule_for(load_policy(argv[1]), option("--finish", None))
    rows = compare_with_simulator(argv[1], results, noise="--noise" in argv,
                                  camera=option("--camera", "d435"), seed=int(option("--seed", "0")),
                                  max_cycles=int(option("--max-cycles", "0")) or None,
                                  conditions=option("--conditions", "ideal"),
                                  speed_scale=float(option("--speed-scale", "1")), finish=finish)
    (logs / "sim-comparison.json").write_text(json.dumps(rows, indent=2) + "\n")
    print(report.text_table(*comparison_table(rows)))


def commit() -> str:
    """The checkout's commit, with '+changes' when its tracked files differ from it."""
    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True)
    dirty = subprocess.run(["git", "diff", "--quiet", "HEAD", "--", "kobuki", "onboard", "offline"], cwd=ROOT)
    return head.stdout.strip() + ("+changes" if dirty.returncode else "")


def sil_result(job: Job, stdout: str) -> tuple[dict, str]:
    """The software in the loop's runs (sil-summary.json, without log paths), the simulator beside them
    (sim-comparison.json), finishes per start, speed-ups; and the printed tables."""
    logs = Path(job.argv[job.argv.index("--out") + 1])
    runs = json.loads((logs / "sil-summary.json").read_text())
    for r in runs:
        r.pop("log", None)
    comparison = json.loads((logs / "sim-comparison.json").read_text())
    per_start = {}
    for r in runs:
        key = f"{r['track']} {r['start']}"
        per_start[key] = per_start.get(key, 0) + int(r["finished"])
    stops = {}
    for r in runs:
        stops[r["stop_reason"]] = stops.get(r["stop_reason"], 0) + 1
    virtual, wall = sum(r["virtual_s"] for r in runs), sum(r["wall_s"] for r in runs)
    result = {"comparison": comparison, "finishes_per_track_and_start": per_start, "stop_reasons": stops,
              "virtual_s": round(virtual, 1), "run_wall_s": round(wall, 1),
              "speedup": round(virtual / wall, 1) if wall else None, "runs_detail": runs}
    tables = stdout[stdout.find("\n\n") + 2:] if "\n\n" in stdout else stdout
    return result, "```\n" + tables.strip() + "\n```\n"


def export_paper_preset(logs: Path) -> None:
    """models/td3_paper (the paper preset's 500-episode checkpoint) as an ONNX file under LOGS."""
    target = logs / "td3_paper.onnx"
    if target.is_file():
        return
    done = subprocess.run([*RACER, "export", "models/td3_paper", "--out", str(target)], cwd=ROOT,
                          capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"racer export models/td3_paper failed: {done.stderr.strip()[-400:]}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "results" / "conditions")
    parser.add_argument("--logs", type=Path, default=ROOT / "runs" / "conditions",
                        help="SIL field logs and the exported paper preset (default runs/conditions)")
    parser.add_argument("--jobs", type=int, default=1, help="racer processes at once (default 1)")
    parser.add_argument("--only", action="append", default=[], metavar="TEXT",
                        help="run only jobs whose name contains TEXT (repeatable: any of them)")
    parser.add_argument("--skip", action="append", default=[], metavar="TEXT",
                        help="leave out jobs whose name contains TEXT (repeatable)")
    parser.add_argument("--sil-runs", type=int, default=10, metavar="N",
                        help="runs per track and start of the protocol in the fast world (default 10)")
    parser.add_argument("--mujoco-runs", type=int, default=10, metavar="N",
                        help="the same in the MuJoCo world (default 10)")
    parser.add_argument("--force", action="store_true", help="redo files that are up to date")
    parser.add_argument("--list", action="store_true", help="print the jobs and whether each is up to date")
    parser.add_argument("--summary-only", action="store_true", help="only rebuild summary.md")
    parser.add_argument("--compare-in", type=Path, help=argparse.SUPPRESS)  # the second step of a SIL run
    parser.add_argument("--argv", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.compare_in:
        compare_in(args.compare_in, json.loads(args.argv))
        return 0
    args.out.mkdir(parents=True, exist_ok=True)
    args.logs.mkdir(parents=True, exist_ok=True)
    pols = policies(args.logs)
    todo = [j for j in jobs(pols, args.logs, args.sil_runs, args.mujoco_runs)
            if (not args.only or any(t in j.name for t in args.only))
            and not any(t in j.name for t in args.skip)]
    digests = {p: sha256(source_of(p, pols)) for p in pols}
    pending = [j for j in todo if args.force or not up_to_date(args.out, j, digests[j.policy])]
    if args.list:
        for j in todo:
            print(f"{'todo' if j in pending else 'done'}  {j.name}")
        return 0
    if not args.summary_only:
        if any(j.policy == "td3_paper" for j in pending):
            export_paper_preset(args.logs)
        t0 = time.perf_counter()
        print(f"{len(pending)} of {len(todo)} files to make, {args.jobs} at a time", flush=True)

        def one(job: Job) -> None:
            if not args.force and up_to_date(args.out, job, digests[job.policy]):
                return  # made meanwhile by another run of this script
            try:
                wall = run_job(job, args.out, digests[job.policy])
                print(f"{job.name}: {wall:.0f} s", flush=True)
            except RuntimeError as error:
                print(error, file=sys.stderr, flush=True)

        with ThreadPoolExecutor(max_workers=max(args.jobs, 1)) as pool:
            list(pool.map(one, pending))
        print(f"all done in {time.perf_counter() - t0:.0f} s", flush=True)
    from results_by_condition_summary import write_summary  # benches/, beside this script

    write_summary(args.out, PAPER_NAMES, PAPER_REAL, PAPER_SIM)
    print(f"summary: {args.out / 'summary.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
