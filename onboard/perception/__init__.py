"""From a camera frame to what the policy reads: ArUco detection with pose, and the state, pair
and reward functions that the simulator shares."""
