import pytest

from lap_warp.config import load_yaml, merge, parse_overrides
from lap_warp.errors import LapWarpError
from lap_warp.registry import get_task


def cfg():
    return get_task("a1_flat").make_cfg()


def test_overrides_parse_and_apply():
    c = merge(cfg(), parse_overrides(["rewards.task=0.5", "env.num_envs=64", "sim.cone=pyramidal", "runner.hidden_dims=[64, 64]"]))
    assert c.rewards["task"].weight == 0.5 and c.rewards["task"].params == {"sharpness": 5.0}  # a bare number: the weight
    assert c.env.num_envs == 64 and c.sim.cone == "pyramidal"
    assert c.runner.hidden_dims == (64, 64)


def test_scientific_notation_is_a_number():
    # YAML 1.1 reads "1e-6" as a string; a float field takes it as the number it means.
    c = merge(cfg(), parse_overrides(["sim.tolerance=1e-6", "runner.learning_rate=3E-4"]))
    assert c.sim.tolerance == 1e-6 and c.runner.learning_rate == 3e-4
    with pytest.raises(LapWarpError, match="expected a number"):
        merge(cfg(), parse_overrides(["sim.tolerance=1e-"]))


def test_unknown_key_lists_valid_keys():
    with pytest.raises(LapWarpError, match=r"unknown config key 'env.num_env'.*num_envs"):
        merge(cfg(), parse_overrides(["env.num_env=3"]))


def test_bad_type_is_rejected():
    with pytest.raises(LapWarpError, match="expected an integer"):
        merge(cfg(), parse_overrides(["env.num_envs=many"]))
    with pytest.raises(LapWarpError, match="not one of"):
        merge(cfg(), parse_overrides(["sim.cone=round"]))


def test_bad_override_syntax():
    with pytest.raises(LapWarpError, match="expected key.path=value"):
        parse_overrides(["env.num_envs"])


def test_bad_yaml_is_one_line_that_says_where(tmp_path):
    with pytest.raises(LapWarpError) as e:
        parse_overrides(["runner.hidden_dims=[64, 64"])
    assert "not valid YAML (expected ',' or ']'" in str(e.value) and "\n" not in str(e.value)
    bad = tmp_path / "bad.yaml"
    bad.write_text("rewards:\n  task: [1, 2\nenv: {}\n")
    with pytest.raises(LapWarpError) as e:
        load_yaml(bad)
    assert str(e.value).endswith("at line 3, column 4") and "\n" not in str(e.value)


def test_factory_returns_fresh_configs():
    a = cfg()
    a.rewards["task"].weight = 9.0
    assert cfg().rewards["task"].weight == 1.0


def test_yaml_words_that_yaml_1_1_read_as_booleans_stay_words():
    """``--set eval.velocity=off`` names a choice: only true / false are booleans (YAML 1.2), in
    overrides and config files alike."""
    from lap_warp.config import parse_overrides, read_yaml

    assert parse_overrides(["eval.velocity=off", "a=yes", "b=On", "c=true", "d=False"]) == {
        "eval": {"velocity": "off"}, "a": "yes", "b": "On", "c": True, "d": False}
    assert read_yaml("eval: {terrain: off, every: 2}\nflag: TRUE\n") == {"eval": {"terrain": "off", "every": 2},
                                                                       "flag": True}
    from lap_warp.task_cfg import TaskCfg

    cfg = merge(TaskCfg(), parse_overrides(["eval.velocity=off"]))
    assert cfg.eval.velocity == "off"
