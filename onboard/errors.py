"""The one exception type for expected failures the user can fix.

The `racer` command turns a RacerError into a single line on stderr and a non-zero exit
(``exit_code``), never a traceback. kobuki/ has its own KobukiError (it imports nothing from here);
the command treats both the same way.
"""


class RacerError(Exception):
    """An expected failure: bad input, a missing device, a refused policy file."""

    exit_code = 1


class ConfigError(RacerError):
    """A bad configuration, policy or calibration: refused before anything moves."""

    exit_code = 2
