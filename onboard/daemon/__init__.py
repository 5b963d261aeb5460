"""The robot's 5 Hz loop: the daemon, its safety rules, field logs and systemd notification."""
