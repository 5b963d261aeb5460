"""Software in the loop: the unchanged onboard daemon driving the Kobuki emulator through a
simulated world and a rendered camera."""
