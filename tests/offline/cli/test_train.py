"""`racer train`'s arguments: a bad one is one clear line of usage error."""

from __future__ import annotations

import pytest

from onboard.cli import main


@pytest.mark.parametrize("argv, message", [
    (["--algo", "sac", "--out", "x"], "invalid choice"),
    (["--algo", "td3", "--episodes", "0", "--out", "x"], "positive whole number"),
    (["--algo", "td3"], "--out"),
    (["--algo", "td3", "--preset", "slow", "--out", "x"], "invalid choice"),
])
def test_bad_arguments_are_one_clear_error(argv, message, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["train", *argv])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert message in err.splitlines()[-1]
