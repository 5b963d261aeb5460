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

from offline.render import TrackRenderer
from offline.track import build_track
from onboard.detect import MarkerDetector, refine_corners_on_edges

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


def best_times(calls: list, repeats: int) -> np.ndarray:
    """Best wall time (s) of each call over ``repeats`` rounds through all of them.

    Rounds spread each call's repeats over the whole run, so a burst of load from other processes on
    a shared machine spoils one round, not the figure.
    """
    best = np.full(len(calls), np.inf)
    for _ in range(repeats):
        for k, call in enumerate(calls):
            start = time.perf_counter()
            call()
            best[k] = min(best[k], time.perf_counter() - start)
    return best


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
    total, corners_only, refine, pose, render = (best_times(c, args.repeats) for c in calls.values())
    ms = lambda v: f"median {1000 * np.median(v):6.2f} ms  p90 {1000 * np.percentile(v, 90):6.2f} ms"  # noqa: E731
    print(
        f"{len(scenes)} frames of 640x480 with 10 detected markers, OpenCV {cv2.__version__}, "
        f"{cv2.getNumThreads()} OpenCV threads, best of {args.repeats} rounds per frame"
    )
    print(f"  detect (total)              {ms(total)}")
    print(f"    ArUco detection + SUBPIX  {ms(corners_only)}")
    print(f"    edge-line refinement      {ms(refine)}")
    print(f"    solvePnP (10 markers)     {ms(pose)}")
    print(f"  render (synthetic camera)   {ms(render)}")


if __name__ == "__main__":
    main()
