"""The foot-contact diagram: stance from contact forces, the pairs in step, and its checks."""

import numpy as np
import pytest

from lap_warp.errors import LapWarpError
from lap_warp.tools import gait_diagram

NAMES = ["FR_foot", "FL_foot", "RR_foot", "RL_foot"]


def rollout(tmp_path, pattern, name="rollout.npz", dt=0.01, steps=400):
    """A record whose feet stand (100 N) or swing (0 N) as ``pattern(t) -> [4] bool``."""
    force = np.array([[pattern(t)] for t in range(steps)], dtype=np.float32) * 100.0  # [T, 1 world, 4]
    path = tmp_path / name
    np.savez(path, foot_force=force, foot_names=np.array(NAMES), control_dt=np.float64(dt))
    return path


def trot(t):  # diagonal pairs together, a 0.4 s cycle
    first = (t // 20) % 2 == 0
    return [first, not first, not first, first]  # FR, FL, RR, RL: FR with RL, FL with RR


def bound(t):
    first = (t // 20) % 2 == 0
    return [first, first, not first, not first]


def test_pairs_in_step_name_the_gait(tmp_path):
    stance, names, dt = gait_diagram.load_contacts(rollout(tmp_path, trot), 0, 1.0, 2.0, 1.0)
    assert stance.shape == (200, 4) and dt == 0.01
    assert gait_diagram.pair_agreement(stance, names) == {"diagonal": 1.0, "lateral": 0.0, "front/rear": 0.0}
    stance, names, _ = gait_diagram.load_contacts(rollout(tmp_path, bound, "b.npz"), 0, 1.0, 2.0, 1.0)
    assert gait_diagram.pair_agreement(stance, names)["front/rear"] == 1.0
    assert gait_diagram.pair_agreement(stance[:, :2], names[:2]) == {}  # not a quadruped: no pairs


def test_the_diagram_is_written_with_one_panel_per_rollout(tmp_path, capsys):
    out = gait_diagram.main([str(rollout(tmp_path, trot)), str(rollout(tmp_path, bound, "b.npz")),
                             "--labels", "x1", "x4", "--out", str(tmp_path / "gait.png")])
    assert out.stat().st_size > 5_000
    text = capsys.readouterr().out
    assert "x1: stance share FR_foot 50%" in text and "diagonal 100%" in text and "front/rear 100%" in text


def test_bad_input_is_one_clear_error(tmp_path):
    path = rollout(tmp_path, trot, steps=100)
    with pytest.raises(LapWarpError, match="window ends at 3.00 s"):
        gait_diagram.main([str(path), "--out", str(tmp_path / "g.png")])
    with pytest.raises(LapWarpError, match="--world 3"):
        gait_diagram.main([str(path), "--world", "3", "--start", "0", "--seconds", "0.5", "--out", str(tmp_path / "g.png")])
    old = tmp_path / "old.npz"
    np.savez(old, qpos=np.zeros((2, 1, 3)))
    with pytest.raises(LapWarpError, match="no foot_force"):
        gait_diagram.main([str(old), "--out", str(tmp_path / "g.png")])
    with pytest.raises(LapWarpError, match="2 labels for 1 rollouts"):
        gait_diagram.main([str(path), "--labels", "a", "b", "--out", str(tmp_path / "g.png")])
    assert not (tmp_path / "g.png").exists()
