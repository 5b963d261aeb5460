"""Measure the real detector on rendered frames: the simulator's measured detection model.

    python benches/bench_detection_model.py [--frames 3] [--glare-frames 24] [--glare-id-frames 4]
                                            [--glare-only] [--out docs/detection_model.json]

For every cell of a grid over distance (track units), viewing angle (degrees between the marker's
normal and the line of sight), horizontal blur length (px) and signal (light x gain x exposure over
the reference exposure, offline/world/imaging/formation.py) at two gains, renders ``--frames`` frames
of markers at that distance and angle (three side by side, 17 degrees apart, from 1.5 units on; one
nearer) at those of the track's marker heights that fit in the frame at that distance, through the
image formation (ink, exposure with clipping, shot and read noise at 2 grey levels times the gain;
blur from turning at the rate that smears by the cell's length in 25 ms), and runs the daemon's
detector (onboard/perception/detect.py MarkerDetector, as `build_detector` makes it). Per cell: the
fraction of markers detected (the right id within 20 % + 0.1 units of the truth) and the RMS error
of x and z of those detections, units.

A second, separate measurement, the glare table (``--glare-only`` redoes it alone, keeping the base
table): over distance, signal and g (the glare highlight's peak as a fraction of a white pad's light,
offline/world/imaging/formation.py pad_glare) at blur 0 and gain 1, ``--glare-frames`` frames a cell,
each of three markers with random ids (the highlight's place on the pad is fixed per id) at a viewing
angle drawn within GLARE_SPREAD_DEG (where the mirror directions, so the highlights, are). Each frame
is rendered once and exposed at every g of the axis with the same noise, so a cell's difference from
g = 0 is the glare's alone. Per cell: P(detect), the RMS x and z error, and the false detections (a
wrong id or a z off the truth) per marker shown. Which pads glare blanks depends mostly on the id (the
highlight's place and the pattern are fixed per id), so each id of a 90-pair track (0-180) is also
shown alone at GLARE_ID_POINTS (signal, g) near the edge where pads are blanked, ``--glare-id-frames``
frames each at random distances (1.5-6 units) and angles: its fraction detected ranks the ids.

Writes the tables as JSON (docs/detection_model.json, what offline/world/imaging/detection_model.py
loads) and a readable summary as Markdown beside it (docs/detection_model.md).
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import math
import time
from pathlib import Path

import numpy as np

from offline.world.conditions import IDEAL_SAMPLE
from offline.world.imaging.formation import GLARE_SPREAD_DEG, REFERENCE_EXPOSURE_MS, ImageFormation
from offline.world.render import MarkerRenderer, Markers, Motion
from onboard.camera.intrinsics import D435_640X480
from onboard.perception.detect import MarkerDetector

AXES = {
    "distance_units": [0.5, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0, 11.0],
    "viewing_angle_deg": [0.0, 30.0, 50.0, 65.0, 75.0],
    "blur_px": [0.0, 3.0, 6.0, 10.0, 15.0, 22.0],
    "signal": [0.25, 0.5, 1.0, 2.0, 4.0],
    "gain": [1.0, 4.0],
}
# Glare blanks a pad's black cells once the highlight's grey, 255 x signal x g, nears a white pad's
# full white: a sharp edge near signal x g = 0.5, so g is fine there and signal twice as fine as AXES.
GLARE_AXES = {
    "distance_units": AXES["distance_units"],
    "signal": [0.25, 0.5, 0.71, 1.0, 1.41, 2.0, 2.83, 4.0],
    "glare": [0.0, 0.1, 0.2, 0.25, 0.3, 0.35, 0.4, 0.5, 0.6, 0.8],
}
GLARE_IDS = 181  # the ids of a 90-pair track, as build_detector's max_id
GLARE_ID_POINTS = ((1.0, 0.5), (1.0, 0.6), (1.0, 0.8), (1.41, 0.4), (2.0, 0.25), (2.0, 0.3))  # (signal, g)
HEIGHTS_UNITS = (0.1, 0.5, 0.6)  # the track's marker centre heights (the camera at 0.3)
READ_NOISE = 2.0  # grey levels at gain 1 (docs/conditions.md)
BEARINGS_DEG = (-17.0, 0.0, 17.0)
ROOT = Path(__file__).resolve().parents[1]


def in_frame_heights(distance: float) -> tuple[float, ...]:
    """The track's marker heights whose whole pad is in the frame at ``distance`` (the camera's own
    height, 0.3, when none is: the model is of the detector, not of the field of view)."""
    half_height = distance * (D435_640X480.height / 2.0) / D435_640X480.fy * 0.9
    fits = tuple(h for h in HEIGHTS_UNITS if abs(h - 0.3) + 0.1 < half_height)
    return fits or (0.3,)


def cell_scene(distance: float, angle_deg: float, rng) -> Markers:
    """Markers at ``distance`` ahead of a robot at the origin looking along +x, each seen at
    ``angle_deg`` off its normal (turned either way at random), at the track's heights."""
    bearings = BEARINGS_DEG if distance >= 1.5 else (0.0,)
    ids, xy, yaw, height = [], [], [], []
    for b in bearings:
        b = math.radians(b + rng.uniform(-3, 3))
        ids.append(int(rng.integers(1, 180)))
        xy.append((distance * math.cos(b), distance * math.sin(b)))
        yaw.append(b + math.pi + math.radians(angle_deg) * rng.choice([-1.0, 1.0]))
        height.append(float(rng.choice(in_frame_heights(distance))))
    return Markers(np.array(ids), np.array(xy), np.array(yaw), np.array(height))


def measure_cell(detector, distance, angle_deg, blur_px, signal, gain, frames: int, seed: int):
    """(markers shown, detected, sum of x error^2, sum of z error^2) over ``frames`` frames of a cell."""
    rng = np.random.default_rng(seed)
    exposure_ms = REFERENCE_EXPOSURE_MS
    sample = dataclasses.replace(IDEAL_SAMPLE, name="measure", exposure_ms=exposure_ms, gain=gain,
                                 light=signal / gain, read_noise=READ_NOISE)
    w = blur_px / (exposure_ms / 1000.0 * D435_640X480.fx)
    shown = found = 0
    sx = sz = 0.0
    for k in range(frames):
        markers = cell_scene(distance, angle_deg, rng)
        renderer = MarkerRenderer(markers, D435_640X480)
        formation = ImageFormation(sample, D435_640X480, seed=int(rng.integers(1 << 30)))
        grey = renderer.render_grey((0.0, 0.0, 0.0), motion=Motion(w_rad_s=w, exposure_s=exposure_ms / 1e3))
        frame = formation.expose(grey, renderer, (0.0, 0.0, 0.0), k)
        truth = renderer.marker_centres_camera((0.0, 0.0, 0.0))
        row = {int(i): j for j, i in enumerate(markers.ids)}
        shown += len(markers.ids)
        for d in detector.detect(frame):
            j = row.pop(d.id, None)
            if j is not None and abs(d.z - truth[j, 2]) < 0.2 * truth[j, 2] + 0.1:
                found += 1
                sx += (d.x - truth[j, 0]) ** 2
                sz += (d.z - truth[j, 2]) ** 2
    return shown, found, sx, sz


def measure_glare_row(detector, distance, signal, glares, frames: int, seed: int):
    """(shown, detected, sum of x error^2, sum of z error^2, false detections), each (len(glares),),
    over ``frames`` frames at one distance and signal, every frame exposed at each g of ``glares``."""
    rng = np.random.default_rng(seed)
    sample = dataclasses.replace(IDEAL_SAMPLE, name="measure", exposure_ms=REFERENCE_EXPOSURE_MS, gain=1.0,
                                 light=signal, read_noise=READ_NOISE)
    shown, found, false = np.zeros((3, len(glares)), int)
    sx, sz = np.zeros((2, len(glares)))
    for k in range(frames):
        markers = cell_scene(distance, rng.uniform(0.0, GLARE_SPREAD_DEG), rng)
        renderer = MarkerRenderer(markers, D435_640X480)
        formation = ImageFormation(sample, D435_640X480, seed=int(rng.integers(1 << 30)))
        grey = renderer.render_grey((0.0, 0.0, 0.0))
        truth = renderer.marker_centres_camera((0.0, 0.0, 0.0))
        for i, g in enumerate(glares):
            frame = formation.expose(grey, renderer, (0.0, 0.0, 0.0), k, glare=np.full(len(markers.ids), g))
            row = {int(m): j for j, m in enumerate(markers.ids)}
            shown[i] += len(markers.ids)
            for d in detector.detect(frame):
                j = row.pop(d.id, None)
                if j is not None and abs(d.z - truth[j, 2]) < 0.2 * truth[j, 2] + 0.1:
                    found[i] += 1
                    sx[i] += (d.x - truth[j, 0]) ** 2
                    sz[i] += (d.z - truth[j, 2]) ** 2
                else:
                    false[i] += 1
    return shown, found, sx, sz, false


def measure_glare(axes: dict, frames: int, seed: int = 0) -> dict:
    """The glare table over ``axes`` (a dict like GLARE_AXES): p_detect, x_rms_units, z_rms_units,
    false_per_marker, markers, each (distance, signal, g)."""
    detector = MarkerDetector(D435_640X480, max_id=180)
    d_axis, s_axis, g_axis = axes["distance_units"], axes["signal"], axes["glare"]
    shape = (len(d_axis), len(s_axis), len(g_axis))
    shown, found, false = np.zeros((3, *shape), int)
    sx, sz = np.zeros((2, *shape))
    for n, (i, j) in enumerate(itertools.product(range(shape[0]), range(shape[1]))):
        shown[i, j], found[i, j], sx[i, j], sz[i, j], false[i, j] = measure_glare_row(
            detector, d_axis[i], s_axis[j], g_axis, frames, seed=seed * 1_000_003 + 7_000_000 + n)
    false_per_marker = (false / shown).round(4).tolist()
    return {"axes": axes, **_rates(shown, found, sx, sz), "false_per_marker": false_per_marker}


def measure_glare_by_id(frames: int, seed: int = 0, ids=range(GLARE_IDS)) -> list[float]:
    """Per id (0..GLARE_IDS-1 by default): the fraction of ``frames`` frames at each of GLARE_ID_POINTS
    in which the detector finds it, alone at a random distance (1.5-6 units), bearing and viewing angle."""
    detector = MarkerDetector(D435_640X480, max_id=GLARE_IDS - 1)
    rng = np.random.default_rng(seed * 1_000_003 + 9_000_000)
    found = np.zeros(len(ids))
    samples = [dataclasses.replace(IDEAL_SAMPLE, name="measure", exposure_ms=REFERENCE_EXPOSURE_MS,
                                   light=signal, read_noise=READ_NOISE) for signal, _ in GLARE_ID_POINTS]
    formations = [ImageFormation(sample, D435_640X480, seed=n, highlight_shift=(0.0, 0.0))  # one room
                  for n, sample in enumerate(samples)]
    for n, marker_id in enumerate(ids):
        for k in range(frames):
            distance, bearing = rng.uniform(1.5, 6.0), math.radians(rng.uniform(-17.0, 17.0))
            yaw = bearing + math.pi + math.radians(rng.uniform(-GLARE_SPREAD_DEG, GLARE_SPREAD_DEG))
            markers = Markers(np.array([marker_id]), np.array([[distance * math.cos(bearing),
                                                                distance * math.sin(bearing)]]),
                              np.array([yaw]), np.array([float(rng.choice(in_frame_heights(distance)))]))
            renderer = MarkerRenderer(markers, D435_640X480)
            grey = renderer.render_grey((0.0, 0.0, 0.0))
            for formation, (_, g) in zip(formations, GLARE_ID_POINTS, strict=True):
                frame = formation.expose(grey, renderer, (0.0, 0.0, 0.0), marker_id * frames + k, glare=[g])
                found[n] += any(d.id == marker_id for d in detector.detect(frame))
    return (found / (frames * len(GLARE_ID_POINTS))).round(4).tolist()


def _rates(shown, found, sx, sz) -> dict:
    """P(detect) and the RMS x and z errors (NaN where nothing was detected) of a table's counts."""
    with np.errstate(invalid="ignore", divide="ignore"):
        x_rms, z_rms = np.sqrt(sx / found), np.sqrt(sz / found)
    return {
        "p_detect": (found / shown).round(4).tolist(),
        "x_rms_units": np.where(found > 0, x_rms, np.nan).round(5).tolist(),
        "z_rms_units": np.where(found > 0, z_rms, np.nan).round(5).tolist(),
        "markers": shown.tolist(),
    }


def measure(axes: dict, frames: int, seed: int = 0, progress=None) -> dict:
    """The table over ``axes`` (a dict like AXES): p_detect, x_rms_units, z_rms_units, markers."""
    detector = MarkerDetector(D435_640X480, max_id=180)  # as build_detector makes it for a 90-pair track
    shape = tuple(len(v) for v in axes.values())
    shown, found = np.zeros(shape, int), np.zeros(shape, int)
    sx, sz = np.zeros(shape), np.zeros(shape)
    for n, index in enumerate(itertools.product(*(range(s) for s in shape))):
        values = [axis[i] for axis, i in zip(axes.values(), index, strict=True)]
        shown[index], found[index], sx[index], sz[index] = measure_cell(
            detector, *values, frames=frames, seed=seed * 1_000_003 + n)
        if progress is not None and n % 200 == 0:
            progress(n, int(np.prod(shape)))
    return {"axes": axes, **_rates(shown, found, sx, sz)}


def markdown(table: dict) -> str:
    """The table's summary: P(detect) against distance for each angle, blur and signal at gain 1."""
    axes, p = table["axes"], np.array(table["p_detect"])
    z = np.array(table["z_rms_units"], dtype=float)
    d = axes["distance_units"]
    head = "| | " + " | ".join(f"{v:g}" for v in d) + " |\n|---|" + "---|" * len(d) + "\n"
    out = [HEADER.format(frames=table["frames_per_cell"], markers=int(np.sum(table["markers"])))]
    sig1, blur0, ang0 = axes["signal"].index(1.0), axes["blur_px"].index(0.0), 0
    sections = (
        ("viewing angle (blur 0, signal 1, gain 1)", "viewing_angle_deg", "deg",
         lambda i: p[:, i, blur0, sig1, 0]),
        ("blur (viewing angle 0, signal 1, gain 1)", "blur_px", "px", lambda i: p[:, ang0, i, sig1, 0]),
        ("signal (viewing angle 0, blur 0, gain 1)", "signal", "", lambda i: p[:, ang0, blur0, i, 0]),
        ("signal at gain 4 (viewing angle 0, blur 0)", "signal", "", lambda i: p[:, ang0, blur0, i, 1]),
        ("blur at viewing angle 50 (signal 1, gain 1)", "blur_px", "px", lambda i: p[:, 2, i, sig1, 0]),
    )
    for title, axis, unit, pick in sections:
        out.append(f"\n### P(detect) by distance (units) and {title}\n\n" + head)
        for i, v in enumerate(axes[axis]):
            out.append(f"| {v:g} {unit} | " + " | ".join(f"{x:.2f}" for x in pick(i)) + " |\n")
    out.append("\n### RMS z error (units) by distance, viewing angle 0, blur 0, signal 1, gain 1\n\n" + head)
    out.append("| z | " + " | ".join("-" if math.isnan(x) else f"{x:.3f}" for x in z[:, 0, blur0, sig1, 0])
               + " |\n")
    if "glare" in table:
        out.append(glare_markdown(table["glare"], head))
    return "".join(out)


def glare_markdown(glare: dict, head: str) -> str:
    """The glare table's summary: by distance and g at signal 1 and 2 (bright's range is 1-2.4)."""
    axes = glare["axes"]
    p, z, false = (np.array(glare[k], dtype=float) for k in ("p_detect", "z_rms_units", "false_per_marker"))
    out = [GLARE_HEADER.format(frames=glare["frames_per_cell"], markers=int(np.sum(glare["markers"])),
                               angle=GLARE_SPREAD_DEG)]
    for signal in (1.0, 2.0):
        s = axes["signal"].index(signal)
        for title, values, fmt in (("P(detect)", p, "{:.2f}"), ("RMS z error (units)", z, "{:.3f}"),
                                   ("false detections per marker", false, "{:.2f}")):
            out.append(f"\n### {title} by distance (units) and glare g, signal {signal:g}\n\n" + head)
            for i, g in enumerate(axes["glare"]):
                cells = ("-" if math.isnan(x) else fmt.format(x) for x in values[:, s, i])
                out.append(f"| g {g:g} | " + " | ".join(cells) + " |\n")
    by_id = np.array(glare["detected_by_id"])
    points = ", ".join(f"({s:g}, {g:g})" for s, g in glare["id_points"])
    out.append(f"\n### Fraction found by id under glare, at (signal, g) {points}\n\n"
               f"All {len(by_id)} ids: mean {by_id.mean():.2f}, {np.mean(by_id < 0.1) * 100:.0f} % of them"
               f" under 0.1, {np.mean(by_id > 0.9) * 100:.0f} % over 0.9. Ids 0-30 (the protocol's):\n\n")
    for first in range(0, 31, 16):
        ids = range(first, min(first + 16, 31))
        out.append("| id | " + " | ".join(str(i) for i in ids) + " |\n|---|" + "---|" * len(ids) + "\n")
        out.append("| found | " + " | ".join(f"{by_id[i]:.2f}" for i in ids) + " |\n\n")
    return "".join(out).rstrip("\n") + "\n"


HEADER = """# The measured detection model

Generated by `python benches/bench_detection_model.py` (do not edit by hand): the daemon's detector
(onboard/perception/detect.py) on frames of the fast renderer through the image formation
(offline/world/imaging/formation.py), {frames} frames per cell, {markers} markers in all. The full
table is docs/detection_model.json; offline/world/imaging/detection_model.py interpolates it for the
simulator's camera under every condition but `ideal`. Axes: distance in track units (0.85 m), viewing
angle between the marker's normal and the line of sight, horizontal blur length in px (the turn
during the exposure), signal = light x gain x exposure / 25 ms (1 = the lab's white pad at full
white), gain (noise grows with it). A detection counts when its id is right and its z is within 20 %
+ 0.1 units of the truth.
"""

GLARE_HEADER = """
## Glare

A separate table by distance, signal and g, the glare highlight's peak as a fraction of a white pad's
light (offline/world/imaging/formation.py `pad_glare`: the episode's glare x facing^2 x the mirror
lobe), at blur 0 and gain 1, the viewing angle drawn within 0-{angle:g} degrees (where the mirror
directions are) and random ids (the highlight's place on the pad is fixed per id): {frames} frames
per cell, each exposed at every g with the same noise, {markers} markers in all.

The simulator combines it with the table above: glare leaves the fraction P_glare(g) / P_glare(0) of
the pads (at most 1 and never more than at a lower g: glare only takes pads away; 1 where P_glare(0)
is 0) and each error std
becomes sqrt(std^2 + max(rms(g)^2 - rms(0)^2, 0)), the glare table interpolated at the marker's
distance, signal and g. Which pads glare takes is not drawn per frame: near the edge where pads are
blanked the detector finds a given pad in nearly every frame or in nearly none (the last table: each
id measured alone; the highlight's place on the pad is fixed), so each episode of the simulator ranks
its pads at random (`pad_rank`: id x the golden ratio plus a shift drawn per episode, modulo 1) and a
pad is lost while its rank is not below that fraction, the same pads for the whole episode. Which
pads a room blanks is chance and not this renderer's ids. False detections (a wrong id, or a z off the
truth) are counted but not modelled.
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=3, help="frames per cell (3 markers each, 1 nearer)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--glare-frames", type=int, default=24, help="frames per cell of the glare table")
    parser.add_argument("--glare-id-frames", type=int, default=4,
                        help="frames per id and point of the glare ranking of ids")
    parser.add_argument("--glare-only", action="store_true",
                        help="measure the glare table alone, keeping --out's base table")
    parser.add_argument("--out", default=str(ROOT / "docs" / "detection_model.json"))
    args = parser.parse_args()
    start = time.perf_counter()
    def progress(n, total):
        print(f"cell {n} of {total}, {time.perf_counter() - start:.0f} s", flush=True)

    out = Path(args.out)
    if args.glare_only:
        table = json.loads(out.read_text())
    else:
        table = measure(AXES, args.frames, args.seed, progress=progress)
        table = {"frames_per_cell": args.frames, "seed": args.seed, "read_noise": READ_NOISE,
                 "reference_exposure_ms": REFERENCE_EXPOSURE_MS, "intrinsics": "D435_640X480", **table}
    table["glare"] = {"frames_per_cell": args.glare_frames, "blur_px": 0.0, "gain": 1.0,
                      "viewing_angle_deg": [0.0, GLARE_SPREAD_DEG],
                      **measure_glare(GLARE_AXES, args.glare_frames, args.seed),
                      "id_frames": args.glare_id_frames, "id_points": GLARE_ID_POINTS,
                      "detected_by_id": measure_glare_by_id(args.glare_id_frames, args.seed)}
    out.write_text(json.dumps(table, separators=(",", ":")) + "\n")
    out.with_suffix(".md").write_text(markdown(table))
    print(f"wrote {out} and {out.with_suffix('.md')} in {time.perf_counter() - start:.0f} s")


if __name__ == "__main__":
    main()
