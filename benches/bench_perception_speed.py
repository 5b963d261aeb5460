"""Detection + pose time per 640x480 frame with 10 markers in view, and the synthetic camera's time.

Collects rendered frames of the paper's tracks in which the detector finds exactly 10 markers, then
times MarkerDetector.detect on them (ArUco detection, edge refinement and solvePnP per marker), its
parts, and TrackRenderer.render for the same poses (the software in the loop renders one frame per
control step).

    python benches/bench_perception_speed.py [--frames 40] [--repeats 5]
"""

from __future__ import annotations

import argparse
import math
import time

import cv2
import numpy as np

from offline.world.render import TrackRenderer
from offline.world.track import build_track
from onboard.perception.corners import refine_corners_on_edges
from onboard.perception.detect import MarkerDetector

TRACKS = ("oval-acw", "0,-90", "90,0", "-45,60")


def frames_with(markers: int, count: int, rng):
    """(renderer, pose, image) triples whose frames show exactly ``markers`` detected markers."""
    found = []
    renderers = [TrackRenderer(build_track(spec, noise=True, seed=k)) for k, spec in enumerate(TRACKS)]
    detector = MarkerDetector(renderers[0].intrinsics)
    while len(found) < count:
        renderer = renderers[int(rng.integers(len(renderers)))]
        line = renderer.track.centerline
        i = int(rng.integers(0, len(line) - 20))
        d = line[min(i + 1, len(line) - 1)] - line[i]
        pose = (
            line[i, 0],
            line[i, 1] + rng.uniform(-0.4, 0.4),
            math.atan2(d[1], d[0]) + rng.uniform(-0.3, 0.3),
        )
        image = renderer.render(pose)
        if len(detector.detect(image)) == markers:
            found.append((renderer, pose, image))
    return found


def best_times(calls: list, repeats: int) -> tuple[np.ndarray, np.ndarray]:
    """Best wall time and best CPU time of this thread (s) of each call over ``repeats`` rounds.

    Rounds spread each call's repeats over the whole run, so a burst of load from other processes on
    a shared machine spoils one round, not the figure. The thread's CPU time is what the work costs
    when nothing else competes for the core (with one OpenCV thread it is all the work).
    """
    wall = np.full(len(calls), np.inf)
    cpu = np.full(len(calls), np.inf)
    for _ in range(repeats):
        for k, call in enumerate(calls):
            start, start_cpu = time.perf_counter(), time.thread_time()
            call()
            wall[k] = min(wall[k], time.perf_counter() - start)
            cpu[k] = min(cpu[k], time.thread_time() - start_cpu)
    return wall, cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=40)
    parser.add_argument("--repeats", type=int, default=7, help="timing rounds (each frame's best is kept)")
    parser.add_argument("--threads", type=int, default=None, help="cv2.setNumThreads (default: OpenCV's)")
    args = parser.parse_args()
    if args.threads is not None:
        cv2.setNumThreads(args.threads)
    rng = np.random.default_rng(1)
    scenes = frames_with(10, args.frames, rng)
    detector = MarkerDetector(scenes[0][0].intrinsics)
    aruco = MarkerDetector(scenes[0][0].intrinsics, refine_edges=False)
    calls = {"total": [], "corners": [], "refine": [], "pose": [], "render": []}
    for renderer, scene_pose, image in scenes:
        grey = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        raw, _ = aruco.detect_corners(image)
        raw_array = np.array(raw)
        calls["total"].append(lambda image=image: detector.detect(image))
        calls["corners"].append(lambda image=image: aruco.detect_corners(image))
        calls["refine"].append(lambda g=grey, c=raw_array: refine_corners_on_edges(g, c, 6))
        calls["pose"].append(lambda c=raw: [detector.solve_pose(x) for x in c])
        calls["render"].append(lambda r=renderer, p=scene_pose: r.render(p))
    print(
        f"{len(scenes)} frames of 640x480 with 10 detected markers, OpenCV {cv2.__version__}, "
        f"{cv2.getNumThreads()} OpenCV threads, best of {args.repeats} rounds per frame"
    )
    print(f"{'':30}{'wall median':>12}{'p90':>8}{'CPU median':>12}{'p90':>8}  (ms)")
    labels = {
        "total": "detect (total)",
        "corners": "  ArUco detection + SUBPIX",
        "refine": "  edge-line refinement",
        "pose": "  solvePnP (10 markers)",
        "render": "render (synthetic camera)",
    }
    for name, label in labels.items():
        wall, cpu = (1000 * t for t in best_times(calls[name], args.repeats))
        print(
            f"{label:30}{np.median(wall):12.2f}{np.percentile(wall, 90):8.2f}"
            f"{np.median(cpu):12.2f}{np.percentile(cpu, 90):8.2f}"
        )


if __name__ == "__main__":
    main()
