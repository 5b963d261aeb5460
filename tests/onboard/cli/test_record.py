"""`racer record` and recordings through the rest of the robot's software: rendered frames recorded
through a software device play back into `racer detect` with the same detections as the folder they
came from, and through the daemon (`racer onboard` and an in-process 300-cycle run with the Kobuki
emulator) to their end, without a stale-frame stop, ending with a logged stop and the base at zero."""

from __future__ import annotations

import json
import subprocess
import sys

import cv2
import pytest

from offline.world.render import TrackRenderer
from offline.world.track import build_track
from onboard.camera.intrinsics import D435_640X480, save_calibration
from onboard.daemon.fieldlog import find_logs, read_log


def racer(*args, timeout=180):
    return subprocess.run(
        [sys.executable, "-m", "onboard.cli", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


@pytest.fixture(scope="module")
def start_line_frames(tmp_path_factory):
    """A folder of 640x480 rendered views down the straight segment, 4 poses 0.1 units apart, and the
    D435 calibration file."""
    root = tmp_path_factory.mktemp("rendered")
    track = build_track("straight")
    renderer = TrackRenderer(track, D435_640X480)
    x, y, yaw = track.start_pose("C")
    frames = root / "frames"
    frames.mkdir()
    for i in range(4):
        cv2.imwrite(str(frames / f"{i:03d}.png"), renderer.render((x + 0.1 * i, y, yaw)))
    save_calibration(D435_640X480, root / "d435.json")
    return frames, root / "d435.json"


def detections(result):
    assert result.returncode == 0, result.stderr
    return [(r["seq"], r["detections"], r["state"]) for r in map(json.loads, result.stdout.splitlines())]


def test_a_recorded_folder_gives_the_same_detections_as_the_folder(tmp_path, start_line_frames):
    frames, calibration = start_line_frames
    out = tmp_path / "run.db3"
    result = racer("record", "--camera", f"replay:{frames}", "--calibration", calibration, "--out", out)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == f"racer record: 4 frames 640x480 -> {out}"
    from_folder = detections(
        racer("detect", "--camera", f"replay:{frames}", "--calibration", calibration, "--json")
    )
    from_recording = detections(
        racer("detect", "--camera", f"realsense:{out}", "--calibration", calibration, "--json")
    )
    assert len(from_folder) == 4 and all(d for _, d, _ in from_folder)
    assert from_recording == from_folder  # bit-identical images: the very same detections
    # the recording's own intrinsics (float32 in the file) give the same markers, nearly the same poses
    own = detections(racer("detect", "--camera", f"realsense:{out}", "--json"))
    assert [[m["id"] for m in d] for _, d, _ in own] == [[m["id"] for m in d] for _, d, _ in from_folder]
    assert all(
        abs(a["z"] - b["z"]) < 1e-4
        for (_, da, _), (_, db, _) in zip(own, from_folder, strict=True)
        for a, b in zip(da, db, strict=True)
    )


def test_record_errors_are_one_line(tmp_path, start_line_frames):
    frames, calibration = start_line_frames
    cases = [
        (["--camera", f"replay:{frames}", "--out", tmp_path / "a.db3"], 2, "does not know its intrinsics"),
        (["--camera", f"replay:{frames}", "--out", tmp_path / "a.bag"], 2, ".db3 files"),
        (
            [
                "--camera",
                f"replay:{frames}",
                "--calibration",
                calibration,
                "--depth",
                "--out",
                tmp_path / "a.db3",
            ],
            2,
            "gives no depth",
        ),
        (["--camera", "realsense", "--out", tmp_path / "a.db3"], 1, "no RealSense camera connected"),
    ]
    for args, code, message in cases:
        result = racer("record", *args)
        lines = result.stderr.strip().splitlines()
        assert result.returncode == code and len(lines) == 1 and message in lines[0], result.stderr


def test_seconds_limits_a_recording_by_the_cameras_time(tmp_path, start_line_frames):
    frames, calibration = start_line_frames
    out = tmp_path / "short.db3"
    args = ["--camera", f"replay:{frames}", "--fps", 10, "--seconds", 0.25, "--calibration", calibration]
    result = racer("record", *args, "--out", out)
    assert result.returncode == 0 and "3 frames" in result.stdout, result.stderr  # t = 0, 0.1, 0.2 s


@pytest.fixture
def five_hz_recording(tmp_path, start_line_frames):
    """recording(n): n frames of the start line at 5 fps, as the daemon records them."""
    from onboard.camera.recording import CameraRecorder

    image = cv2.imread(str(sorted(start_line_frames[0].iterdir())[0]))

    def make(n: int):
        path = tmp_path / f"start-{n}.db3"
        with CameraRecorder(path, D435_640X480, fps=5.0) as recorder:
            for i in range(n):
                recorder.write(image, 100.0 + 0.2 * i)
        return path

    return make


def test_a_recording_runs_through_racer_onboard_to_its_end(tmp_path, five_hz_recording, emulator):
    recording = five_hz_recording(15)  # 3 s
    config = tmp_path / "racer.toml"
    config.write_text(
        f'[camera]\nuri = "realsense:{recording}"\n[run]\ntrack = "straight"\nstart = "C"\npairs = 15\n'
        "autostart = true\n[log]\nrecord_camera = true\n"
    )
    log_dir = tmp_path / "logs"
    command = ["onboard", "--config", config, "--port", emulator.path, "--log-dir", log_dir]
    result = racer(*command, timeout=60)
    assert result.returncode == 0, result.stderr
    assert "stops: camera_ended" in result.stderr and "stale_frame" not in result.stderr
    (path,) = find_logs([log_dir])
    log = read_log(path)
    assert log.footer["stop_reason"] == "camera_ended"
    seqs = [c.frame.seq for c in log.cycles]
    assert seqs[0] == 0 and max(seqs) == 14 and all(c.safety.move for c in log.cycles)
    assert emulator.commanded == (0, 0)
    # the run's own camera recording, beside its log, replays through racer detect
    replayed = detections(racer("detect", "--camera", f"realsense:{path.with_suffix('.db3')}", "--json"))
    assert len(replayed) == len(set(seqs)) and all(d for _, d, _ in replayed)


def test_300_cycles_of_a_recording_through_the_daemon_without_a_stale_frame(
    tmp_path, five_hz_recording, emulator
):
    """The daemon on virtual time (the recording paced on the same clock), the emulated base on real time."""
    from kobuki.driver import KobukiDriver
    from onboard.camera.playback import PlaybackSource
    from onboard.clocks import VirtualClock
    from onboard.config import load_config
    from onboard.control.policy import load_policy
    from onboard.daemon.loop import Daemon
    from onboard.perception.detect import MarkerDetector

    recording = five_hz_recording(300)
    clock = VirtualClock(start_s=10.0)
    camera = PlaybackSource(recording, realtime=True, clock=clock.now)
    config = load_config(
        None, {"run.autostart": True, "run.track": "straight", "run.start": "C", "run.pairs": 15}
    )
    with KobukiDriver(emulator.path) as driver:
        daemon = Daemon(
            config,
            camera=camera,
            detector=MarkerDetector(D435_640X480),
            policy=load_policy("pursuit"),
            driver=driver,
            clock=clock,
            log_dir=tmp_path / "logs",
        )
        result = daemon.run()
    assert result.stop_reasons == ["camera_ended"] and result.deadline_misses == 0
    log = read_log(result.log_paths[0])
    assert len(log.cycles) == 300 and log.footer["stop_reason"] == "camera_ended"
    assert [c.frame.seq for c in log.cycles] == list(range(300))  # each recorded frame once, in order
    assert all(c.safety.move and c.frame.age_s < 0.2 + 1e-6 for c in log.cycles)
    assert driver.last_command == (0, 0)
