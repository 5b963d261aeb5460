"""The `racer kobuki` command (kobuki/cli/kobuki.py): its argument parser and run."""
