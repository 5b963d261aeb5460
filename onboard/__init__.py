"""The robot runtime: camera, ArUco detection, state, policy, safety, daemon, field logs."""
