"""Studies of many training runs (`racer sweep`): the TOML config and its grid of trials (study.py), the
trials on Ray (runner.py), statistics across seeds (stats.py), the goals a policy is held to (goals.py)
and the report per configuration (report.py). docs/sweeps.md describes the whole."""
