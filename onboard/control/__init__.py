"""What turns a state into a command: the ONNX policy runtime and the pursuit baseline."""
