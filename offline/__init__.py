"""The workstation half: simulator, training, export, evaluation, synthetic camera, SIL, reports.

Importing it registers the Gymnasium environments ``racer/ArucoTrack-v0`` and
``racer/ArucoTrackDiscrete-v0`` (see offline/world/env.py). Registration names entry points only (nothing
heavy is imported) and is skipped when gymnasium is not installed.
"""


def _register_envs() -> None:
    try:
        import gymnasium
    except ImportError:  # an install without the offline extra
        return
    for name, single, vector in (
        ("racer/ArucoTrack-v0", "ArucoTrackEnv", "ArucoTrackVectorEnv"),
        ("racer/ArucoTrackDiscrete-v0", "ArucoTrackDiscreteEnv", "ArucoTrackDiscreteVectorEnv"),
    ):
        if name not in gymnasium.registry:
            gymnasium.register(
                id=name,
                entry_point=f"offline.world.env:{single}",
                vector_entry_point=f"offline.world.env:{vector}",
            )


_register_envs()
