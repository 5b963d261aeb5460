"""The track bank: every track a simulator may use, in tables padded to common widths so that robots
index them by number (track * pieces per track + piece: one ``take`` serves a whole batch)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from offline.world.camera import OCCLUDER_SPAN
from offline.world.centerline import MIN_LENGTH2
from offline.world.rules import finish_crossing, finish_line, world_window
from offline.world.track import START_OFFSETS, Track, TrackSpecError
from onboard.errors import ConfigError

START_NAMES = ("L", "C", "R")
# Marker ids inside the simulator (track specs keep them <= track.MAX_MARKER_ID): int16 moves a
# quarter of int64's bytes through the camera and the state functions.
ID_DTYPE = np.int16
FAR_UNITS = 1e4  # where padding markers stand: never seen nor hit


class TrackBank:
    """Tracks, their markers, centre lines, world windows and starts, as arrays over (track, ...).

    Track t's centre-line pieces are columns t * pieces_per_track ... of `pieces` (padded with
    zero-length pieces at the finish); its markers rows 0 ... of marker_xy[t] (padded far away).
    The markers that exist on a piece (offline/world/rules.py world_window) are its row of
    `candidates`: `window` rows of the window, then `fold_rows` rows of fold-back markers (none on
    most tracks), padded with a far marker.
    """

    def __init__(self, specs: Sequence[str], tracks: Sequence[Track], camera_range: float):
        self.specs, self.tracks = tuple(specs), list(tracks)
        t = len(self.tracks)
        pieces_per_track = [tr.pieces.shape[1] for tr in self.tracks]
        self.kc = max(pieces_per_track) + 1  # pieces per track, padding included
        self.max_vertex = np.array(pieces_per_track) - 1  # each track's last piece
        self._lay_windows(camera_range)
        self._lay_markers()
        self._lay_centerlines()
        self.num_pairs = np.array([tr.num_pairs for tr in self.tracks])
        lines = [finish_line(tr) for tr in self.tracks]  # the fields of each track's FinishLine, (T, ...)
        self.finish_point = np.array([f.point for f in lines])
        self.finish_forward = np.array([f.forward for f in lines])
        self.finish_half_length = np.array([f.half_length for f in lines])
        self.finish_armed_s = np.array([f.armed_s for f in lines])
        self.start = np.zeros((t, 3, 3))  # (track, L/C/R, x y yaw)
        for i, tr in enumerate(self.tracks):
            for k, name in enumerate(START_NAMES):
                self.start[i, k] = tr.start_pose(name)
        self.occlusion_offsets = range(1, min(OCCLUDER_SPAN, self.window - 1) + 1)  # within the window

    def finish_crossing(self, tr: np.ndarray, before_xy: np.ndarray, xy: np.ndarray, s: np.ndarray):
        """rules.finish_crossing of robots on tracks tr (N,) stepping from before_xy to xy (N, 2)."""
        return finish_crossing(before_xy, xy, s, self.finish_point[tr], self.finish_forward[tr],
                               self.finish_half_length[tr], self.finish_armed_s[tr])

    def _lay_windows(self, camera_range: float) -> None:
        """candidates (T * Kc, K + F): the markers that exist at each piece, as rows of the track's
        marker arrays (K = window, the widest window; F = fold_rows, the most fold-back markers);
        fold_count (T * Kc,): the fold-back markers of each piece (the rest of its F rows pad);
        window_key (T * Kc,): the same number for neighbouring pieces of a track with the same row."""
        windows = [world_window(tr, camera_range) for tr in self.tracks]
        self.window = max(1, *(int((w.hi - w.lo).max()) for w in windows))  # K
        self.fold_rows = max(w.fold.shape[1] for w in windows)  # F
        pad = max(len(tr.marker_ids) for tr in self.tracks) + self.window - 1  # a padding marker's row
        rows = np.full((len(self.tracks), self.kc, self.window + self.fold_rows), pad, dtype=np.int64)
        for i, w in enumerate(windows):
            k = len(w.lo)
            inside = np.arange(self.window) < (w.hi - w.lo)[:, None]
            rows[i, :k, : self.window] = np.where(inside, w.lo[:, None] + np.arange(self.window), pad)
            rows[i, :k, self.window : self.window + w.fold.shape[1]] = np.where(w.fold >= 0, w.fold, pad)
            rows[i, k:] = rows[i, k - 1]
        self.candidates = rows.reshape(len(self.tracks) * self.kc, -1)
        self.fold_count = np.sum(self.candidates[:, self.window :] != pad, axis=1)  # (T * Kc,)
        changes = np.any(self.candidates[1:] != self.candidates[:-1], axis=1)
        self.window_key = np.cumsum(np.append(0, changes))

    def _lay_markers(self) -> None:
        t, mpad = len(self.tracks), max(len(tr.marker_ids) for tr in self.tracks) + self.window
        self.marker_xy = np.full((t, mpad, 2), FAR_UNITS)
        self.marker_yaw = np.zeros((t, mpad))
        self.marker_height = np.zeros((t, mpad))
        self.marker_ids = np.full((t, mpad), -1, dtype=ID_DTYPE)
        for i, tr in enumerate(self.tracks):
            m = len(tr.marker_ids)
            self.marker_xy[i, :m] = tr.marker_xy
            self.marker_yaw[i, :m] = tr.marker_normal_yaw
            self.marker_height[i, :m] = tr.marker_height
            self.marker_ids[i, :m] = tr.marker_ids

    def _lay_centerlines(self) -> None:
        """pieces (6, T * Kc), with passed_at_piece (T * Kc,) and next_pair_s (R, T * Kc) beside it."""
        t, kc = len(self.tracks), self.kc
        rows = max(tr.next_pair_s.shape[0] for tr in self.tracks)
        self.pieces = np.zeros((6, t, kc))
        self.passed_at_piece = np.zeros((t, kc), dtype=np.int64)
        self.next_pair_s = np.full((rows, t, kc), np.inf)
        for i, tr in enumerate(self.tracks):
            k = tr.pieces.shape[1]
            self.pieces[:, i, :k] = tr.pieces
            self.pieces[:2, i, k:] = tr.centerline[-1, :, None]  # padding: zero-length pieces at the end
            self.pieces[4, i, k:], self.pieces[5, i, k:] = MIN_LENGTH2, tr.length
            self.passed_at_piece[i, :k], self.passed_at_piece[i, k:] = tr.passed_at_piece, tr.num_pairs
            self.next_pair_s[: len(tr.next_pair_s), i, :k] = tr.next_pair_s
        self.pieces = self.pieces.reshape(6, -1)
        self.passed_at_piece = self.passed_at_piece.reshape(-1)
        self.next_pair_s = self.next_pair_s.reshape(rows, -1)


class FirstViews:
    """When a reset draws nothing at random (no track noise, no detection noise or dropout, no latency,
    no conditions), the first view from a start is the same every episode: the simulator works it out
    once per (track, start) and copies it from then on (the cost is in docs/simulator.md)."""

    def __init__(self, num_tracks: int, state: dict[str, np.ndarray]):
        self.known = np.zeros((num_tracks, len(START_NAMES)), dtype=bool)
        self.views = {name: np.zeros((num_tracks, len(START_NAMES), *a.shape[1:]), dtype=a.dtype)
                      for name, a in state.items()}

    def fill(self, rows: np.ndarray, tr: np.ndarray, start: np.ndarray, state: dict[str, np.ndarray],
             work_out) -> None:
        """The per-robot arrays of `state` at rows (on tracks tr, starts start): those seen before copied,
        the others worked out by work_out(rows) (which writes into `state`) and remembered."""
        known = self.known[tr, start]
        if not known.all():
            new = ~known
            work_out(rows[new])
            for name, values in state.items():
                self.views[name][tr[new], start[new]] = values[rows[new]]
            self.known[tr[new], start[new]] = True
        for name, values in state.items():
            values[rows[known]] = self.views[name][tr[known], start[known]]


def start_codes(starts, n: int) -> np.ndarray | None:
    """Start codes 0/1/2 (L/C/R) per robot, or None for a random start per episode."""
    if isinstance(starts, str):
        if starts == "random":
            return None
        starts = [starts]
    codes = []
    for s in starts:
        key = str(s).upper()
        if key not in START_OFFSETS:
            raise ConfigError(f"unknown start {s!r}: use L, C, R, 'random' or a sequence of them")
        codes.append(START_NAMES.index(key))
    return np.array(codes)[np.arange(n) % len(codes)]


def check_sim_arguments(num_envs: int, tracks, track_assignment: str):
    """BatchSim's tracks argument as a list of specs or None; ConfigError / TrackSpecError when bad."""
    if num_envs < 1:
        raise ConfigError(f"num_envs must be >= 1, got {num_envs}")
    if isinstance(tracks, str):
        tracks = [tracks]
    if tracks is not None and len(tracks) == 0:
        raise TrackSpecError("tracks: give at least one track spec, or None for random two-segment tracks")
    if track_assignment not in ("cycle", "random"):
        raise ConfigError(f"track_assignment must be 'cycle' or 'random', got {track_assignment!r}")
    return tracks
