"""The headline tables of benches/results_by_condition.py's files, with the paper's figures beside them:
summary.md in the same directory (rebuilt from whatever files exist; a missing file is a missing row)."""

from __future__ import annotations

import json
from pathlib import Path

CONDITIONS = ("ideal", "lab", "dim", "bright")
TRACKS = ("left", "straight", "right", "all")
POLICY_ORDER = ("pursuit", "td3", "td3_noise", "dqn", "dqn_noise", "td3_paper")


def load(out: Path) -> dict[str, dict]:
    files = {}
    for path in sorted(out.glob("*.json")):
        try:
            files[path.stem] = json.loads(path.read_text())
        except ValueError:
            continue
    return files


def ordered(names) -> list[str]:
    names = set(names)
    return [p for p in POLICY_ORDER if p in names] + sorted(names - set(POLICY_ORDER))


def pct(value) -> str:
    return "-" if value is None else f"{value:.1f}"


def group(result: dict, suite: str, name: str) -> dict | None:
    return result.get("suites", {}).get(suite, {}).get("groups", {}).get(name)


def finish(result: dict, suite: str, name: str):
    g = group(result, suite, name)
    return None if g is None else g["finish_pct"]


def stress_low(result: dict) -> str:
    """The lowest stress row's Finish % (no-noise and noise tracks together) and its name."""
    groups = result.get("suites", {}).get("stress", {}).get("groups", {})
    if not groups:
        return "-"
    name, g = min(groups.items(), key=lambda kv: kv[1]["finish_pct"])
    mean = sum(v["finish_pct"] for v in groups.values()) / len(groups)
    return f"{mean:.1f} (lowest {g['finish_pct']:.1f}: {name})"


def sim_table(files: dict, paper_names: dict, paper_sim: dict) -> list[str]:
    rows = ["| policy | conditions | segments Finish % no-noise / noise | oval (CW + ACW, L/C/R x 30) "
            "Finish % no-noise / noise | stress rows: mean Finish % (lowest row) | jitter rad/s, segments "
            "no-noise | wall s | paper (Gazebo, no conditions): segments / oval Finish % |",
            "|---|---|---|---|---|---|---|---|"]
    policies = ordered({k.split("-")[1] for k in files if k.startswith("sim-")})
    for policy in policies:
        for cond in CONDITIONS:
            r = files.get(f"sim-{policy}-{cond}")
            if r is None:
                continue
            seg = (f"{pct(finish(r, 'segments', 'no-noise track'))} / "
                   f"{pct(finish(r, 'segments', 'noise track'))}")
            oval = (f"{pct(finish(r, 'oval', 'no-noise track, total'))} / "
                    f"{pct(finish(r, 'oval', 'noise track, total'))}")
            g = group(r, "segments", "no-noise track")
            paper = paper_sim.get(paper_names.get(policy, ""))
            paper_cell = (f"{paper[0][0]:.1f} / {paper[0][1]:.1f}; {paper[1][0]:.1f} / {paper[1][1]:.1f}"
                          if paper else "")
            rows.append(f"| {policy} | {cond} | {seg} | {oval} | {stress_low(r)} | "
                        f"{g['jitter']:.4f} | {r['generated']['wall_s']:.0f} | {paper_cell} |" if g else "")
    return rows


def sil_row(r: dict) -> dict[str, dict]:
    return {row["track"]: row for row in r.get("comparison", [])}


def sil_table(files: dict, paper_names: dict, paper_real: dict) -> list[str]:
    rows = ["| policy | world | conditions | runs | left / straight / right / total Finish % (SIL) | "
            "AVG Distance % total (log) | simulator, same episodes: total Finish % | gap, points "
            "(per track, total [95 % CI]) | speed-up (virtual / wall), load | "
            "hand-over timeouts (runs with one) | "
            "paper, real robot at 0.5 speed: Finish % left / straight / right / total |",
            "|---|---|---|---|---|---|---|---|---|---|---|"]
    names = [k for k in files if k.startswith("sil-")]
    for policy in ordered({k.split("-")[1] for k in names}):
        for world in ("fast", "mujoco"):
            for cond in CONDITIONS:
                r = files.get(f"sil-{policy}-{cond}-{world}")
                if r is None:
                    continue
                by = sil_row(r)
                sil = " / ".join(pct(by.get(t, {}).get("sil_finish_pct")) for t in TRACKS)
                gaps = ", ".join(f"{by[t]['sil_finish_pct'] - by[t]['sim_finish_pct']:+.1f}"
                                 for t in TRACKS if t in by)
                total = by.get("all", {})
                if total.get("gap_ci95_points"):  # the total's 95 % interval (files made since 0.7.0)
                    gaps += " [{:+.1f}, {:+.1f}]".format(*total["gap_ci95_points"])
                paper = paper_real.get(paper_names.get(policy, ""))
                paper_cell = " / ".join(f"{v:.1f}" for v in paper[0]) if paper else ""
                load = r["generated"]["load_average_start"][0]
                detail = r.get("runs_detail", [])
                timeouts = (f"{sum(x['handover_timeouts'] for x in detail)} "
                            f"({sum(x['handover_timeouts'] > 0 for x in detail)})")
                rows.append(f"| {policy} | {world} | {cond} | {total.get('runs', '-')} | {sil} | "
                            f"{pct(total.get('sil_avg_distance_pct_log'))} | "
                            f"{pct(total.get('sim_finish_pct'))} | "
                            f"{gaps} | {r.get('speedup')}x, {load:.1f} | {timeouts} | {paper_cell} |")
    return rows


def scan_table(files: dict) -> list[str]:
    rows = ["| policy | speed scale | sim segments Finish % no-noise / noise | sim oval Finish % "
            "no-noise / noise | sim mean steps, segments no-noise | SIL protocol Finish % (runs) | "
            "simulator, same episodes | SIL stops |", "|---|---|---|---|---|---|---|---|"]
    policies = ordered({k.split("-")[2] for k in files if k.startswith("scan-")}
                       | {k.split("-")[1] for k in files if k.startswith("sim-") and k.endswith("-lab")})
    scales = sorted({float(k.rsplit("-x", 1)[1]) for k in files if k.startswith("scan-")} | {1.0})
    for policy in policies:
        for scale in scales:
            sim = files.get(f"sim-{policy}-lab" if scale == 1.0 else f"scan-sim-{policy}-lab-x{scale:g}")
            sil = files.get(f"sil-{policy}-lab-fast" if scale == 1.0 else f"scan-sil-{policy}-lab-x{scale:g}")
            if sim is None and sil is None:
                continue
            cells = [policy, f"{scale:g}"]
            if sim is not None:
                g = group(sim, "segments", "no-noise track")
                cells += [f"{pct(finish(sim, 'segments', 'no-noise track'))} / "
                          f"{pct(finish(sim, 'segments', 'noise track'))}",
                          f"{pct(finish(sim, 'oval', 'no-noise track, total'))} / "
                          f"{pct(finish(sim, 'oval', 'noise track, total'))}", f"{g['mean_steps']:.0f}"]
            else:
                cells += ["-", "-", "-"]
            if sil is not None:
                total = sil_row(sil).get("all", {})
                stops = ", ".join(f"{k} {v}" for k, v in sorted(sil.get("stop_reasons", {}).items()))
                cells += [f"{pct(total.get('sil_finish_pct'))} ({total.get('runs')})",
                          pct(total.get("sim_finish_pct")), stops]
            else:
                cells += ["-", "-", "-"]
            rows.append("| " + " | ".join(cells) + " |")
    return rows


def write_summary(out: Path, paper_names: dict, paper_real: dict, paper_sim: dict) -> Path:
    files = load(out)
    wall = sum(f["generated"]["wall_s"] for f in files.values() if "generated" in f)
    lines = [
        "# Results under the named conditions", "",
        "Generated by `python benches/results_by_condition.py` from the files of this directory (do not "
        "edit by hand); one JSON and one markdown file per run, each with its command, commit, policy "
        f"sha256, wall time and load average. Files here: {len(files)}, {wall / 60:.0f} min of wall time in "
        "all.", "",
        "## Simulator: `racer evaluate POLICY --suite all --conditions NAME`", "",
        *sim_table(files, paper_names, paper_sim), "",
        "## Software in the loop: the paper's real-world protocol", "",
        "`racer sil POLICY --track left --track straight --track right --start LCR --runs 10 --noise "
        "--conditions NAME --world fast|mujoco --compare-sim`; the gap is SIL - simulator on the same "
        "policy, tracks, starts and conditions (goal: within 5 points).", "",
        *sil_table(files, paper_names, paper_real), "",
        "## Speed scan under lab (`--speed-scale S`)", "",
        "The simulator: `racer evaluate POLICY --suite segments,oval --conditions lab --speed-scale S` "
        "(scale 1: the suite-all file); the software in the loop: the protocol with 3 runs per track and "
        "start (scale 1: 10 runs).", "",
        *scan_table(files), "",
    ]
    path = out / "summary.md"
    path.write_text("\n".join(lines))
    return path
