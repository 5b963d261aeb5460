"""A study's config: what it accepts, the one-line errors for what it does not, and its trials' ids."""

from __future__ import annotations

import re
import tomllib

import pytest

from offline.sweep.study import load_study, parse_study
from onboard.cli import main
from onboard.errors import ConfigError

SMALLEST = """
[train]
algo = "td3"
preset = "fast"
episodes = 40

[grid]
seed = [0, 1]

[evaluate]
suites = ["segments"]
"""


def study_of(text: str):
    return parse_study(tomllib.loads(text))


def test_the_smallest_config_gives_one_trial_per_seed():
    trials = study_of(SMALLEST).trials()
    assert [t.seed for t in trials] == [0, 1]
    assert all(t.train | {"seed": 0} == {"algo": "td3", "preset": "fast", "noise": False, "episodes": 40,
                                          "seed": 0, "select": None, "overrides": {}} for t in trials)
    assert trials[0].evaluate["suites"] == ["segments"] and trials[0].evaluate["noise"] == "both"
    assert len({t.trial_id for t in trials}) == 2
    assert len({t.configuration for t in trials}) == 1 and trials[0].label == "td3 fast"


def test_the_grid_is_the_product_of_its_axes_and_hyperparameters_take_the_presets_types():
    study = study_of(SMALLEST.replace("seed = [0, 1]", 'seed = [0, 1, 2]\nactor_lr = [1e-4, 3e-4]\n'
                                      'algo = ["td3"]\nactor_hidden = [[64, 64], [32]]')
                     .replace('algo = "td3"\n', ""))
    trials = study.trials()
    assert len(trials) == 3 * 2 * 2
    assert {t.train["overrides"]["actor_lr"] for t in trials} == {1e-4, 3e-4}
    assert {tuple(t.train["overrides"]["actor_hidden"]) for t in trials} == {(64, 64), (32,)}
    assert len({t.configuration for t in trials}) == 4  # the seed is not part of a configuration
    assert "actor_lr=0.0003" in trials[-1].label


def test_trial_ids_are_stable_and_change_with_what_the_trial_does():
    ids = [t.trial_id for t in study_of(SMALLEST).trials()]
    assert ids == [t.trial_id for t in study_of(SMALLEST).trials()]
    assert ids[0].startswith("seed-0-") and ids[1].startswith("seed-1-")
    reordered = study_of(SMALLEST.replace("seed = [0, 1]", "seed = [1, 0]"))
    assert sorted(t.trial_id for t in reordered.trials()) == sorted(ids)
    assert study_of(SMALLEST.replace("episodes = 40", "episodes = 41")).trials()[0].trial_id != ids[0]
    assert study_of(SMALLEST.replace('["segments"]', '["oval"]')).trials()[0].trial_id != ids[0]
    wider = study_of(SMALLEST.replace("seed = [0, 1]", "seed = [0, 1, 2]"))
    assert [t.trial_id for t in wider.trials()][:2] == ids  # more seeds keep the trials already there


def test_training_conditions_are_an_option_and_the_ideal_world_keeps_the_trials_ids():
    ids = [t.trial_id for t in study_of(SMALLEST).trials()]
    ideal = study_of(SMALLEST.replace('episodes = 40', 'episodes = 40\nconditions = "ideal"'))
    assert [t.trial_id for t in ideal.trials()] == ids
    randomised = study_of(SMALLEST.replace('episodes = 40', 'episodes = 40\nconditions = "random"')).trials()
    assert randomised[0].train["conditions"] == "random" and randomised[0].trial_id != ids[0]
    assert randomised[0].label == "td3 fast under random"
    axis = study_of(SMALLEST.replace("seed = [0, 1]", 'seed = [0]\nconditions = ["ideal", "lab"]')).trials()
    assert [t.train.get("conditions", "ideal") for t in axis] == ["ideal", "lab"]
    with pytest.raises(ConfigError, match=r"\[train\] conditions: unknown conditions 'foggy'"):
        study_of(SMALLEST.replace('episodes = 40', 'episodes = 40\nconditions = "foggy"')).trials()


def test_evaluation_conditions_are_an_option_and_the_ideal_world_keeps_the_trials_ids():
    def evaluated_under(name: str):
        suites = 'suites = ["segments"]'
        return study_of(SMALLEST.replace(suites, f'{suites}\nconditions = "{name}"'))

    ids = [t.trial_id for t in study_of(SMALLEST).trials()]
    ideal = evaluated_under("ideal").trials()
    assert [t.trial_id for t in ideal] == ids and "conditions" not in ideal[0].evaluate
    lab = evaluated_under("lab").trials()
    assert lab[0].evaluate["conditions"] == "lab" and lab[0].trial_id != ids[0]
    with pytest.raises(ConfigError, match=r"\[evaluate\] conditions: unknown conditions 'foggy'"):
        evaluated_under("foggy").trials()


def test_a_config_without_grid_or_evaluate_is_one_trial_of_every_suite():
    (trial,) = study_of('[train]\nalgo = "dqn"\n').trials()
    assert trial.train["preset"] == "fast" and trial.seed == 0
    assert trial.evaluate["suites"] == ["segments", "oval", "stress"]


@pytest.mark.parametrize("text, message", [
    ('[train]\nalgo = "td3"\nepisodes = 40\n[grid]\nseed = [0, 1]\n[evaluat]\n', "unknown section"),
    ('[train]\npreset = "fast"\n', "algo is required"),
    ('[train]\nalgo = "ppo"\n', "[train] algo: unknown algorithm 'ppo'"),
    ('[train]\nalgo = "td3"\n[grid]\npreset = ["fast", "quick"]\n', "[grid] preset: unknown preset 'quick'"),
    ('[train]\nalgo = "td3"\nepisodes = 0\n', "[train] episodes: expected a positive whole number"),
    ('[train]\nalgo = "td3"\n[grid]\nseed = [0, "1"]\n', "[grid] seed: expected int"),
    ('[train]\nalgo = "td3"\n[grid]\nseed = 3\n', "[grid] seed: expected a non-empty list"),
    ('[train]\nalgo = "td3"\n[grid]\nseed = []\n', "[grid] seed: expected a non-empty list"),
    ('[train]\nalgo = "td3"\n[grid]\nseed = [0, 0]\n', "same trial"),
    ('[train]\nalgo = "td3"\nseed = 1\n[grid]\nseed = [0]\n', "also set in [train]"),
    ('[train]\nalgo = "td3"\nlearning_rate = 0.1\n', "[train] learning_rate: not a training option"),
    ('[train]\nalgo = "td3"\n[grid]\nepsilon_decay = [0.9]\n', "[grid] epsilon_decay: not a training option"),
    ('[train]\nalgo = "td3"\n[grid]\nactor_lr = ["fast"]\n', "[grid] actor_lr: expected a number"),
    ('[train]\nalgo = "td3"\nnoise = "yes"\n', "[train] noise: expected bool"),
    ('[train]\nalgo = "td3"\nselect = "best"\n', "[train] select: expected one of validation, last"),
    ('[train]\nalgo = "td3"\n[evaluate]\nsuites = ["laps"]\n', "[evaluate] suites: unknown suite 'laps'"),
    ('[train]\nalgo = "td3"\n[evaluate]\nruns = 0\n', "[evaluate] runs: expected a positive whole number"),
    ('[train]\nalgo = "td3"\n[evaluate]\ncamera = "gopro"\n', "[evaluate] camera: unknown camera preset"),
    ('[train]\nalgo = "td3"\n[evaluate]\ntracks = ["90@x"]\n', "[evaluate] tracks:"),
    ('[train]\nalgo = "td3"\n[evaluate]\ndropout = 1.5\n', "[evaluate] dropout: expected a number in [0, 1)"),
    ('[train]\nalgo = "td3"\n[evaluate]\nrepeats = 2\n', "[evaluate] repeats: unknown option"),
    ('[train]\nalgo = "td3"\n[grid]\nruns = [1, 2]\n', "[grid] runs: not a training option"),
])
def test_a_bad_config_is_one_config_error_naming_the_key(text, message):
    with pytest.raises(ConfigError) as caught:
        study_of(text).trials()
    assert message in str(caught.value)
    assert "\n" not in str(caught.value)


def test_the_command_turns_bad_configs_and_missing_files_into_one_line_and_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    for text, message in (('[train]\nalgo = "td3"\n[grid]\nseed = [0, "x"]\n', "[grid] seed: expected int"),
                          ("[train\nalgo =", "not valid TOML")):
        bad.write_text(text)
        assert main(["sweep", str(bad), "--out", str(tmp_path / "out")]) == 2
        err = capsys.readouterr().err
        assert err.startswith("racer sweep: error: ") and message in err and err.count("\n") == 1
    assert main(["sweep", str(tmp_path / "missing.toml"), "--out", str(tmp_path / "out")]) == 2
    assert "no study config at" in capsys.readouterr().err
    assert main(["sweep", "report", str(tmp_path / "nothing")]) == 2
    assert "holds no study" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()  # nothing was written for a refused config


def test_an_address_where_no_ray_listens_is_one_line_and_exit_2(tmp_path, capsys):
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # free once the socket is closed
    (tmp_path / "study.toml").write_text(SMALLEST)
    assert main(["sweep", str(tmp_path / "study.toml"), "--out", str(tmp_path / "out"),
                 "--address", f"127.0.0.1:{port}"]) == 2
    assert f"--address 127.0.0.1:{port}: no Ray cluster there" in capsys.readouterr().err


def test_load_study_names_the_file(tmp_path):
    path = tmp_path / "study.toml"
    path.write_text(SMALLEST)
    study = load_study(path)
    assert study.text == SMALLEST and len(study.trials()) == 2
    path.write_text(SMALLEST.replace("episodes = 40", "episodes = -1"))
    with pytest.raises(ConfigError, match=f"^{path}: \\[train\\] episodes"):
        load_study(path)


def test_the_sweep_extra_brings_ray_and_scipy_and_the_robots_extra_stays_without_them():
    from pathlib import Path

    root = Path(__file__).resolve().parents[3]
    extras = tomllib.loads((root / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    names = {extra: {re.split(r"[<>=\[ ]", r)[0] for r in reqs} for extra, reqs in extras.items()}
    assert {"ray", "scipy"} <= names["sweep"] and "aruco-racer[sweep]" in extras["dev"]
    assert not {"torch", "ray", "scipy", "mujoco"} & names["onboard"]
    pins = set((root / "constraints.txt").read_text().split())
    assert {"ray==2.61.0", "scipy==1.17.1"} <= pins


def test_a_trial_is_evaluated_under_its_evaluation_conditions():
    from offline.sweep.runner import run_trial

    config = SMALLEST.replace("episodes = 40", "episodes = 20").replace("seed = [0, 1]", "seed = [0]")
    evaluate = 'suites = []\ntracks = ["0x5"]\nruns = 1\nnoise = "off"\nconditions = "lab"'
    config = config.replace('suites = ["segments"]', evaluate)
    (trial,) = study_of(config).trials()
    outcome = run_trial(trial.spec())
    assert "error" not in outcome, outcome.get("log")
    evaluation = outcome["result"]["evaluation"]
    assert evaluation["settings"]["conditions"] == "lab"
    assert list(evaluation["suites"]) == ["track"]
