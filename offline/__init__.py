"""The workstation half: simulator, training, export, evaluation, synthetic camera, SIL, reports.

Importing it registers the Gymnasium environments ``racer/ArucoTrack-v0`` and
``racer/ArucoTrackDiscrete-v0`` (see offline/env.py).
"""
