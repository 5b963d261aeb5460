"""Learning a policy: the agents, the training loop, ONNX export and evaluation in the simulator."""
