"""The Kobuki (Turtlebot2 base) layer: wire protocol, kinematics, serial driver, pty emulator.

Imports nothing beyond the standard library and pyserial."""
