"""The demonstration format: the committed A1 demo loads and is sane, its
documented command makes it again bit for bit, and the loader refuses broken
files with a message that names the problem."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from lap_warp.errors import LapWarpError
from lap_warp.prior.demos import Demonstration, load_demo, model_checksum, save_demo
from robots import a1
from robots.a1.expert import TrotController, TrotParams

DEMO = a1.MODEL_XML.parent / "trot_demo.npz"


@pytest.fixture(scope="module")
def demo() -> Demonstration:
    return load_demo(DEMO, joint_names=a1.JOINT_NAMES, nq=19, nv=18)


def _raw(path=DEMO) -> dict:
    with np.load(path) as data:
        return {k: data[k] for k in data.files}


def _write(tmp_path, raw: dict):
    path = tmp_path / "bad.npz"
    np.savez(path, **raw)
    return path


def test_committed_demo_is_one_trot_cycle(demo):
    assert demo.rate_hz == 100.0
    assert demo.num_steps == 50  # one 2 Hz cycle at 100 Hz
    assert demo.joint_names == a1.JOINT_NAMES
    assert np.all(np.abs(demo.actions) <= 1.0)
    assert 0.2 <= demo.metadata["speed_mps"] <= 0.26
    assert np.all(demo.trunk_height > a1.MIN_TRUNK_HEIGHT)
    assert np.all(np.abs(demo.trunk_rpy[:, 0]) < a1.MAX_ROLL)
    assert np.all(np.abs(demo.trunk_rpy[:, 1]) < a1.MAX_PITCH)
    assert demo.metadata["model_sha256"] == model_checksum(a1.MODEL_XML)
    # The file was made before the expert moved under robots/a1/: its command names the old module.
    assert demo.metadata["command"].split()[:3] in (["python", "-m", "lap_warp.expert"],
                                                    ["python", "-m", "robots.a1.expert"])
    # Derived arrays agree with the full states they were taken from.
    np.testing.assert_allclose(demo.trunk_height, demo.qpos[:, 2])
    np.testing.assert_allclose(demo.joint_pos, demo.qpos[:, 7:])
    np.testing.assert_allclose(demo.base_lin_vel, demo.qvel[:, :3])


def test_save_load_round_trip(tmp_path, demo):
    path = tmp_path / "copy.npz"
    save_demo(path, demo)
    back = load_demo(path)
    assert back.joint_names == demo.joint_names and back.metadata == demo.metadata
    np.testing.assert_array_equal(back.actions, demo.actions)
    np.testing.assert_array_equal(back.qpos, demo.qpos)


def test_reorder_matches_joints_by_name(demo):
    shuffled = tuple(reversed(a1.JOINT_NAMES))
    other = demo.reorder(shuffled)
    for name in a1.JOINT_NAMES:
        i, j = demo.joint_names.index(name), other.joint_names.index(name)
        np.testing.assert_array_equal(demo.actions[:, i], other.actions[:, j])
        np.testing.assert_array_equal(demo.joint_pos[:, i], other.joint_pos[:, j])
    np.testing.assert_array_equal(other.qpos, demo.qpos)  # full states stay in model order


def test_missing_file(tmp_path):
    with pytest.raises(LapWarpError, match="not found"):
        load_demo(tmp_path / "nope.npz")


def test_not_an_npz(tmp_path):
    path = tmp_path / "junk.npz"
    path.write_text("hello")
    with pytest.raises(LapWarpError, match="not a valid .npz"):
        load_demo(path)


def test_missing_key_is_named(tmp_path):
    raw = _raw()
    del raw["actions"], raw["qvel"]
    with pytest.raises(LapWarpError, match=r"lacks the keys \['qvel', 'actions'\]"):
        load_demo(_write(tmp_path, raw))


def test_wrong_shape(tmp_path):
    raw = _raw()
    raw["actions"] = raw["actions"][:, :11]
    with pytest.raises(LapWarpError, match=r"'actions' has shape \[50, 11\], expected \[T, 12\]"):
        load_demo(_write(tmp_path, raw))


def test_inconsistent_length(tmp_path):
    raw = _raw()
    raw["joint_vel"] = raw["joint_vel"][:-1]
    with pytest.raises(LapWarpError, match="same T"):
        load_demo(_write(tmp_path, raw))


def test_model_sizes_checked(tmp_path):
    with pytest.raises(LapWarpError, match=r"'qpos' has shape \[50, 19\], expected \[T, 20\]"):
        load_demo(DEMO, nq=20)


def test_wrong_joint_names_say_which(tmp_path):
    raw = _raw()
    names = list(raw["joint_names"])
    names[0] = "FR_wrong_joint"
    raw["joint_names"] = np.array(names)
    message = r"not in the robot \['FR_wrong_joint'\].*missing from the demo \['FR_hip_joint'\]"
    with pytest.raises(LapWarpError, match=message):
        load_demo(_write(tmp_path, raw), joint_names=a1.JOINT_NAMES)


def test_non_finite(tmp_path):
    raw = _raw()
    raw["joint_vel"] = raw["joint_vel"].copy()
    raw["joint_vel"][3, 2] = np.nan
    with pytest.raises(LapWarpError, match="'joint_vel' holds 1 non-finite"):
        load_demo(_write(tmp_path, raw))


def test_actions_out_of_range(tmp_path):
    raw = _raw()
    raw["actions"] = raw["actions"] * 4.0
    with pytest.raises(LapWarpError, match=r"actions must lie in \[-1, 1\]"):
        load_demo(_write(tmp_path, raw))


def test_metadata_must_be_json(tmp_path):
    raw = _raw()
    raw["metadata"] = np.array("{not json")
    with pytest.raises(LapWarpError, match="not a JSON string"):
        load_demo(_write(tmp_path, raw))
    raw["metadata"] = np.array(json.dumps([1, 2]))
    with pytest.raises(LapWarpError, match="JSON object"):
        load_demo(_write(tmp_path, raw))


def test_trot_targets_diagonal_pairs_in_anti_phase():
    """The expert's gait without simulating: FL moves with RR, FR with RL, the
    two pairs mirror each other, abductions stay at home."""
    ctl = TrotController(a1.JOINT_NAMES, a1.STANDING_JOINT_POS, [TrotParams(left_right_asym=0.0)], a1.MOTOR_GEAR)
    home = np.array(a1.STANDING_JOINT_POS)
    col = {n: i for i, n in enumerate(a1.JOINT_NAMES)}
    for t in (1.1, 1.23, 1.37):  # after the ramp
        d = ctl.targets(t)[0].numpy() - home
        for part in ("thigh", "calf"):
            fl, fr, rl, rr = (d[col[f"{leg}_{part}_joint"]] for leg in ("FL", "FR", "RL", "RR"))
            assert fl == pytest.approx(rr) and fr == pytest.approx(rl) and fl == pytest.approx(-fr)
        assert np.all(d[[col[f"{leg}_hip_joint"] for leg in a1.LEGS]] == 0.0)
    # PD actions are clipped to the motor range.
    q = torch.zeros(1, 12, dtype=torch.float64)
    assert torch.all(ctl.actions(1.0, q, q).abs() <= 1.0)


ARRAYS = ("qpos", "qvel", "joint_pos", "joint_vel", "trunk_height", "trunk_rpy", "base_lin_vel", "actions")


def test_the_documented_command_makes_the_committed_demo_bit_for_bit(tmp_path, demo, capsys):
    """``python -m robots.a1.expert --out robots/a1/trot_demo.npz --overwrite`` (here with
    another --out): every array as committed, to the bit, and the metadata names the command
    and the solver settings it ran with."""
    from robots.a1 import expert

    out = tmp_path / "trot_demo.npz"
    expert.main(["--out", str(out)])
    again = load_demo(out, joint_names=a1.JOINT_NAMES, nq=19, nv=18)
    for key in ARRAYS:
        np.testing.assert_array_equal(getattr(again, key), getattr(demo, key), err_msg=key)
    assert again.rate_hz == demo.rate_hz and again.joint_names == demo.joint_names
    for key in ("params", "measured", "speed_mps", "record_start_s", "model_sha256"):
        assert again.metadata[key] == demo.metadata[key], key
    assert again.metadata["command"] == f"python -m robots.a1.expert --out {out}"
    sim = again.metadata["sim"]
    assert (sim["iterations"], sim["ls_iterations"], sim["timestep"]) == (10, 20, 0.002)
    assert "wrote" in capsys.readouterr().out


def test_the_demo_needs_the_pinned_solver_settings():
    """At SimCfg's training defaults (5 / 10 iterations) the same trot leaves the committed demo
    within its first samples: the pin in ``EXPERT_SIM`` is what the test above rests on."""
    import dataclasses

    import warp as wp

    from lap_warp.sim import SimCfg
    from robots.a1 import expert

    training = SimCfg()
    assert (training.iterations, training.ls_iterations) != (10, 20)  # else this test proves nothing
    cfg = dataclasses.replace(expert.EXPERT_SIM, iterations=training.iterations,
                              ls_iterations=training.ls_iterations)
    with wp.ScopedDevice("cpu"):
        res = expert.simulate(a1, [TrotParams()], record_cycles=0.2, cfg=cfg)
    committed = load_demo(DEMO)
    assert not np.array_equal(res["actions"][0], committed.actions[:10])


def test_every_expert_checks_its_out_before_it_runs(tmp_path):
    """The shared command line: a .npz that does not exist yet (or --overwrite), checked before
    the recorder is called; the command it records is the documented form."""
    from robots.expert_cli import expert_main

    calls = []
    record = lambda args, command: calls.append((args.out, args.overwrite, command))  # noqa: E731
    with pytest.raises(LapWarpError, match="--out must be a .npz file, got x.txt"):
        expert_main(["--out", "x.txt"], "robots.toy.expert", "toy", record)
    (tmp_path / "d.npz").write_text("earlier")
    with pytest.raises(LapWarpError, match="exists; pass --overwrite"):
        expert_main(["--out", str(tmp_path / "d.npz")], "robots.toy.expert", "toy", record)
    assert calls == []
    expert_main(["--out", str(tmp_path / "my demo.npz"), "--fast"], "robots.toy.expert", "toy", record,
                lambda parser: parser.add_argument("--fast", action="store_true"))
    expert_main(["--out", str(tmp_path / "d.npz"), "--overwrite"], "robots.toy.expert", "toy", record)
    assert calls == [
        (str(tmp_path / "my demo.npz"), False, f"python -m robots.toy.expert --out '{tmp_path}/my demo.npz' --fast"),
        (str(tmp_path / "d.npz"), True, f"python -m robots.toy.expert --out {tmp_path}/d.npz --overwrite")]
