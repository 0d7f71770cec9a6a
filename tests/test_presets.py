"""Presets that extend another preset: keys replace the base's one at a time, chains resolve,
loops and bad bases are refused with the file named."""

import json
import re
from pathlib import Path

import pytest

from marl_tsc.env import OPTION_DEFAULTS
from marl_tsc.presets import PRESETS_DIR, TRAIN_KEYS, available, describe, load_preset
from marl_tsc.presets import main as presets_main
from tests.conftest import ABLATION_CITIES

ROOT = Path(__file__).resolve().parents[1]


def test_a_preset_extending_another_changes_only_what_it_names(tmp_path):
    (tmp_path / "mine.toml").write_text(
        f'extends = "{ABLATION_CITIES / "resco_unblock_id.toml"}"\n[env]\nreward = "neg_wait"\n'
        "[dqn]\nhidden = [32]\nreward_scale = 0.005\n[train]\nepisodes = 7\n"
    )
    mine, base = load_preset(tmp_path / "mine.toml"), load_preset(ABLATION_CITIES / "resco_unblock_id.toml")
    assert mine.env == {**base.env, "reward": "neg_wait"}
    assert mine.dqn.hidden == (32,)  # a list replaces the whole list
    assert (mine.dqn.reward_scale, mine.dqn.buffer_size) == (0.005, base.dqn.buffer_size)
    assert (mine.episodes, mine.validate_every, mine.validation_metric) == (7, 20, "delay")
    assert mine.name == "mine" and mine.path == tmp_path / "mine.toml"
    chain = (ABLATION_CITIES / "resco_unblock_id.toml", ABLATION_CITIES / "resco_unblock.toml")
    assert mine.bases == (*chain, PRESETS_DIR / "resco.toml")
    assert load_preset("resco").bases == ()


def test_a_relative_base_is_read_beside_the_extending_file(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "base.toml").write_text("[dqn]\nbatch_size = 64\ngamma = 0.9\n[train]\nepisodes = 3\n")
    (tmp_path / "sub" / "child.toml").write_text('extends = "../base.toml"\n[dqn]\ngamma = 0.5\n')
    child = load_preset(tmp_path / "sub" / "child.toml")
    assert (child.dqn.batch_size, child.dqn.gamma, child.episodes) == (64, 0.5, 3)


def test_bad_bases_are_named(tmp_path):
    mine = tmp_path / "mine.toml"
    mine.write_text('extends = "fast"\n')
    with pytest.raises(ValueError, match=r"mine.toml: extends 'fast': unknown preset 'fast'"):
        load_preset(mine)
    mine.write_text('extends = "nowhere.toml"\n')
    with pytest.raises(ValueError, match=r"mine.toml: extends 'nowhere.toml', but .*nowhere.toml is not a"):
        load_preset(mine)
    mine.write_text("extends = 3\n")
    with pytest.raises(ValueError, match=r"mine.toml: extends must be a preset name or a .toml path, got 3"):
        load_preset(mine)
    mine.write_text('extends = "other.toml"\n')
    (tmp_path / "other.toml").write_text('extends = "mine.toml"\n')
    with pytest.raises(ValueError, match=r"other.toml: extends 'mine.toml', which extends back to it"):
        load_preset(mine)
    # a bad key in a base is named with the base's file, not the file that extends it
    (tmp_path / "other.toml").write_text("[dqn]\nlearning_rat = 0.1\n")
    with pytest.raises(ValueError, match=r"other.toml: unknown key\(s\) \['learning_rat'\] in \[dqn\]"):
        load_preset(mine)
    mine.write_text('extends = "resco"\ndqn = 3\n')
    with pytest.raises(ValueError, match=r"mine.toml: dqn must be a \[dqn\] table"):
        load_preset(mine)


def test_every_shipped_preset_and_ablation_file_loads():
    ablations = sorted((ROOT / "experiments" / "ablation_cities").glob("*.toml"))
    assert available() == ["city", "paper", "resco", "robust"] and ablations
    for preset in [*available(), *ablations]:
        loaded = load_preset(preset)
        assert loaded.episodes >= 1 and loaded.env, preset
    # the ablation files hold only their change, on top of the preset their header names: one of
    # the city learner's lineage (resco...), today's `city` or one of its ablations (city_...)
    for path in ablations:
        text = path.read_text()
        assert re.search(
            r'^extends = "(resco[a-z0-9_]*(\.toml)?|city|city_[a-z0-9_]+\.toml)"$', text, re.M
        ), path.name


def _options(preset) -> dict:
    """Every env option the preset resolves to, lists and tuples alike (as a run's identity)."""
    return json.loads(json.dumps({**OPTION_DEFAULTS, **preset.env}))


@pytest.mark.parametrize("name", available())
def test_a_resolved_preset_is_a_standalone_file_of_the_same_settings(name, tmp_path):
    preset = load_preset(name)
    text = describe(preset)
    (tmp_path / "resolved.toml").write_text(text)
    again = load_preset(tmp_path / "resolved.toml")
    assert again.bases == () and again.dqn == preset.dqn
    assert _options(again) == _options(preset)
    assert [getattr(again, k) for k in TRAIN_KEYS] == [getattr(preset, k) for k in TRAIN_KEYS]
    if name == "city":
        assert "buffer_size = 100000  # city.toml" in text
        assert "delta = 10  # resco.toml" in text and "dueling = false  # default" in text


def test_the_presets_command(capsys):
    assert presets_main(["city"]) == 0
    assert 'sumo_args = ["--ignore-junction-blocker", "60"]  # city.toml' in capsys.readouterr().out
    assert presets_main([str(ABLATION_CITIES / "resco_unblock.toml")]) == 0  # a variant, by path
    assert 'sumo_args = ["--ignore-junction-blocker", "60"]  # resco_unblock.toml' in capsys.readouterr().out
    assert presets_main([]) == 0
    listing = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in listing] == ["city", "paper", "resco", "robust"]
    assert all(len(line.split()) > 3 for line in listing), "each shipped preset prints its purpose"
    assert presets_main(["fast"]) == 2
    assert "error: unknown preset 'fast'" in capsys.readouterr().err


def test_city_is_the_learner_it_was_measured_as():
    """Preset ``city`` resolves to the same settings as the ablation's
    ``city_capped_backlog.toml``, the name under which its results were measured; that is
    ``city_near.toml`` (``city`` until the capped backlog) with the reward alone, that
    ``city_min_green.toml`` (``city`` until the near counts) with the observation alone, and
    that ``resco_city_release_backlog.toml`` (the base of the earlier ablations) with a minimum
    green."""
    city = load_preset("city")
    measured = load_preset(ABLATION_CITIES / "city_capped_backlog.toml")
    assert _options(city) == _options(measured) and city.dqn == measured.dqn
    assert [getattr(city, k) for k in TRAIN_KEYS] == [getattr(measured, k) for k in TRAIN_KEYS]
    assert city.bases == (PRESETS_DIR / "resco.toml",)
    near = load_preset(ABLATION_CITIES / "city_near.toml")
    assert _options(city) == {**_options(near), "reward": "neg_queue_capped_backlog"}
    assert city.dqn == near.dqn
    before = load_preset(ABLATION_CITIES / "city_min_green.toml")
    assert _options(near) == {**_options(before), "observation": "queue_moving_near_phase"}
    assert near.dqn == before.dqn
    older = load_preset(ABLATION_CITIES / "resco_city_release_backlog.toml")
    assert _options(before) == {**_options(older), "min_green": 5.0} and before.dqn == older.dqn


def test_a_purpose_must_be_a_string(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('purpose = 3\nextends = "resco"\n')
    with pytest.raises(ValueError, match=r"bad.toml: purpose must be a one-line string"):
        load_preset(bad)
