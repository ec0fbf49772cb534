"""The velocity-command evaluation (lap_warp.learn.velocity_eval): its figures on constructed
data, the command grid's worlds, the push test's event, and a whole evaluation of a small A1
task whose command term (``HeldVelocityCommand`` below, a stand-in with the interface the
velocity tasks' command has) holds the grid."""

import copy
import json
import math
from types import SimpleNamespace

import numpy as np
import pytest
import torch
from conftest import tensorboard_events

from lap_warp.errors import LapWarpError
from lap_warp.learn.evaluation import Evaluator, eval_line, read_evals
from lap_warp.learn.velocity_eval import (
    COMMAND_GRID,
    GRID_VX,
    VelocityScores,
    grid_assignment,
    grid_commands,
    held_command_term,
    joint_power,
    push_event_cfg,
    velocity_cfgs,
    velocity_line,
    wilson_interval,
)
from lap_warp.registry import get_task
from lap_warp.task_cfg import CommandTermCfg, EvalCfg, EventTermCfg

STAND_IN = "tests.test_velocity_eval:HeldVelocityCommand"
VELOCITY_TASK = "a1_flat_position"


class HeldVelocityCommand:
    """A stand-in base-frame velocity command: ``command`` [N, 3] (vx, vy, wz), drawn uniformly
    in +- ``ranges``; ``hold(command)`` fixes it and stops every draw, ``release()`` resumes."""

    def __init__(self, cfg, task, ranges=(1.0, 0.5, 1.0)):
        self.task, self.ranges = task, torch.tensor(ranges, device=task.device)
        self.command = torch.zeros(task.num_envs, 3, device=task.device)
        self.held = None
        self.holds, self.releases, self.draws_while_held = [], 0, 0

    def resample(self, mask):
        if self.held is not None:
            self.draws_while_held += 1
            return
        drawn = self.task._uniform((self.task.num_envs, 3), 1.0) * self.ranges
        self.command = torch.where(mask[:, None], drawn, self.command)

    def hold(self, command):
        self.held = command.clone()
        self.command = command.clone()
        self.holds.append(command.clone())

    def release(self):
        self.held = None
        self.releases += 1


# ------------------------------------------------------------------ the grid
def test_the_grid_is_36_commands_and_the_worlds_spread_evenly_over_it():
    assert len(COMMAND_GRID) == 36 and len(set(COMMAND_GRID)) == 36
    assert {c[0] for c in COMMAND_GRID} == set(GRID_VX) and {c[1] for c in COMMAND_GRID} == {-0.3, 0.0, 0.3}
    assert {c[2] for c in COMMAND_GRID} == {-0.5, 0.0, 0.5}
    assert grid_assignment(36).tolist() == list(range(36))
    assert torch.bincount(grid_assignment(72), minlength=36).tolist() == [2] * 36
    counts = torch.bincount(grid_assignment(256), minlength=36)
    assert counts.sum() == 256 and set(counts.tolist()) == {7, 8}
    few = grid_assignment(8)  # fewer worlds than commands: spread, every forward speed among them
    assert len(set(few.tolist())) == 8 and {COMMAND_GRID[c][0] for c in few.tolist()} == set(GRID_VX)
    command, index = grid_commands(10, "cpu")
    assert command.shape == (10, 3)
    for world in range(10):
        assert command[world].tolist() == pytest.approx(COMMAND_GRID[int(index[world])])


# ------------------------------------------------------------------ the figures
def test_tracking_rms_of_constructed_steps():
    """World 0 holds grid command 0, world 1 command 1. Steps before the skip and steps not
    counted carry huge errors that must not show; each command weighs the same."""
    command = torch.tensor([COMMAND_GRID[0], COMMAND_GRID[1]], dtype=torch.float32)
    scores = VelocityScores(command, torch.tensor([0, 1]), skip_steps=2, dt=0.01)
    yes, no = torch.tensor([True, True]), torch.tensor([False, False])
    power, speed = torch.zeros(2), torch.zeros(2)
    for step in range(2):  # the start transient
        scores.add(step, yes, command + 50.0, power, speed)
    errors = [torch.tensor([[0.1, 0.0, 0.2], [0.0, 0.3, 0.0]]), torch.tensor([[-0.1, 0.0, 0.2], [0.0, 0.3, 0.0]]),
              torch.tensor([[0.1, 0.0, 0.2], [0.0, 0.3, 0.0]])]
    for k, err in enumerate(errors):
        scores.add(2 + 2 * k, yes, command + err, power, speed)
        scores.add(3 + 2 * k, no, command - 9.0, power, speed)  # e.g. a fallen world's next episode
    r = scores.result(weight=100.0)
    assert r["counted_steps"] == 6 and r["commands_seen"] == 2
    assert r["track_rms"]["vx"] == pytest.approx(math.sqrt((0.01 + 0.0) / 2), rel=1e-5)
    assert r["track_rms"]["vy"] == pytest.approx(math.sqrt((0.0 + 0.09) / 2), rel=1e-5)
    assert r["track_rms"]["wz"] == pytest.approx(math.sqrt((0.04 + 0.0) / 2), rel=1e-5)
    assert r["by_command"][1]["command"] == list(COMMAND_GRID[1])
    assert r["by_command"][1]["rms"] == pytest.approx([0.0, 0.3, 0.0], abs=1e-5)


def test_joint_power_and_cost_of_transport_of_constructed_steps():
    """|tau qdot| summed over joints, the torque the actuator force times its gear; the cost of
    transport E / (m g d) over the worlds with a moving command only."""
    force = torch.tensor([[1.0, -2.0], [0.5, 4.0]])
    joint_vel = torch.tensor([[3.0, 1.0], [-2.0, 0.25]])
    robot = SimpleNamespace(actuator_ids=torch.tensor([0, 1]), joint_vel=joint_vel)
    sim = SimpleNamespace(track_force=False, actuator_force=force, force_mean=force * 0, torch_device="cpu",
                          mjm=SimpleNamespace(actuator_gear=np.array([[2.0, 0, 0, 0, 0, 0], [3.0, 0, 0, 0, 0, 0]])))
    task = SimpleNamespace(sim=sim, robot=robot)
    assert joint_power(task).tolist() == pytest.approx([2 * 1 * 3 + 3 * 2 * 1, 2 * 0.5 * 2 + 3 * 4 * 0.25])
    sim.track_force, sim.force_mean = True, force * 2  # a PD law: the force averaged over the sub-steps
    assert joint_power(task).tolist() == pytest.approx([24.0, 10.0])

    command = torch.tensor([[0.5, 0.0, 0.0], [0.0, 0.0, 0.0]])  # world 1 stands
    scores = VelocityScores(command, torch.tensor([0, 1]), skip_steps=0, dt=0.02, grid_size=2)
    for step in range(5):
        scores.add(step, torch.tensor([True, True]), command, torch.tensor([10.0, 50.0]), torch.tensor([0.5, 0.0]))
    r = scores.result(weight=100.0)
    assert r["power_w"] == pytest.approx(30.0)  # the mean over every counted step of every world
    assert r["cost_of_transport"] == pytest.approx(10.0 / (100.0 * 0.5))
    assert r["track_rms"] == {"vx": 0.0, "vy": 0.0, "wz": 0.0}
    # Each world's own weight (randomised masses): E / sum of m_w g d_w, the standing world out.
    assert scores.result(torch.tensor([200.0, 1.0]))["cost_of_transport"] == pytest.approx(10.0 / (200.0 * 0.5))
    empty = VelocityScores(command, torch.tensor([0, 1]), skip_steps=10, dt=0.02, grid_size=2)
    empty.add(3, torch.tensor([True, True]), command, torch.ones(2), torch.ones(2))  # before the skip
    assert empty.result(100.0)["track_rms"] is None


def test_wilson_interval():
    n, z2 = 256, 1.959963984540054 ** 2
    assert wilson_interval(0, n) == (0.0, pytest.approx(z2 / (n + z2)))  # 0 falls of 256: up to 1.48 %
    low, high = wilson_interval(5, 10)
    assert (low, high) == (pytest.approx(0.2366, abs=1e-4), pytest.approx(0.7634, abs=1e-4))
    a, b = wilson_interval(3, 40), wilson_interval(37, 40)
    assert a[0] < 3 / 40 < a[1] and a == (pytest.approx(1 - b[1]), pytest.approx(1 - b[0]))
    assert all(math.isnan(v) for v in wilson_interval(0, 0))


# ------------------------------------------------------------------ the configs
def test_the_push_test_event_and_the_sets_configs():
    assert push_event_cfg(EvalCfg()) == EventTermCfg("push_base", "interval", (5.0, 5.0), {"velocity": 1.0})
    cfg = get_task("a1_flat").make_cfg()
    friction = EventTermCfg("foot_friction", params={"scale_range": [0.8, 1.2]})
    start = cfg.events["start_state"]
    cfg.events |= {"friction": friction, "push": EventTermCfg("push_base", "interval", (8.0, 15.0), {"velocity": 1.0})}
    cfg.eval.push_interval_s, cfg.eval.push_velocity = 2.0, 0.5
    sets = velocity_cfgs(cfg)
    assert list(sets) == ["nominal", "randomised", "push"] and sets["randomised"] is None
    assert sets["nominal"].events == {"start_state": start}  # randomisation off; the worlds still start
    # The push test keeps the randomisation and replaces the task's own pushes by its own.
    assert sets["push"].events == {"start_state": start, "friction": friction,
                                   "eval_push": EventTermCfg("push_base", "interval", (2.0, 2.0), {"velocity": 0.5})}
    assert len(cfg.events) == 3  # the evaluation's config untouched
    cfg.events = {"start_state": start}
    plain = velocity_cfgs(cfg)
    assert list(plain) == ["nominal", "push"] and plain["nominal"] is None  # nothing to randomise: one run


def test_bad_velocity_settings_are_one_line_errors():
    cfg = get_task("a1_flat").make_cfg()
    cfg.eval.velocity = "sometimes"
    with pytest.raises(LapWarpError, match=r"eval.velocity must be one of \['final', 'all', 'off'\]"):
        Evaluator.wanted(cfg)
    cfg.eval.velocity, cfg.eval.push_interval_s = "final", 0.0
    with pytest.raises(LapWarpError, match="eval.push_interval_s"):
        Evaluator.wanted(cfg)


def test_the_paper_tasks_have_no_command_to_hold(a1_task):
    assert held_command_term(a1_task) is None
    r = {"iteration": 1, "episodes": 4, "walks": True, "fall_share": 0.0, "time_out_share": 1.0,
         "episode_length": 1000.0, "task_return": 900.0, "task_return_std": 1.0, "style_return": None, "time_s": 2.0}
    assert "velocity" not in eval_line(r) and eval_line(r).endswith("| ep len 1000 | 2.0 s")


def test_the_velocity_line():
    def figures(fall, ci):
        return {"episodes": 256, "fall_share": fall, "fall_ci_low": ci[0], "fall_ci_high": ci[1],
                "survival": 1 - fall, "survival_ci_low": 1 - ci[1], "survival_ci_high": 1 - ci[0],
                "track_rms": {"vx": 0.081, "vy": 0.052, "wz": 0.12}, "power_w": 41.23, "cost_of_transport": 0.523}
    v = {"nominal": figures(0.0, (0.0, 0.0148)), "randomised": figures(0.004, (0.001, 0.022)),
         "push": figures(0.027, (0.013, 0.055))}
    assert velocity_line(v) == (" | velocity: rms vx 0.081 vy 0.052 m/s wz 0.120 rad/s | falls 0.0 % [0.0, 1.5] off, "
                                "0.4 % [0.1, 2.2] on | push 97.3 % [94.5, 98.7] no fall | 41.2 W, CoT 0.52")


# ------------------------------------------------------------------ a whole evaluation
@pytest.fixture(scope="module")
def velocity_cfg():
    cfg = get_task(VELOCITY_TASK).make_cfg()  # position control: a small action stands, so steps count
    cfg.env.num_envs = 4
    cfg.env.episode_length = 40
    cfg.commands["base_velocity"] = CommandTermCfg(STAND_IN, {"ranges": (1.0, 0.5, 1.0)}, resampling_s=(0.05, 0.1))
    cfg.events["friction"] = EventTermCfg("foot_friction", params={"scale_range": [0.8, 1.2]})
    cfg.eval.num_envs = 6
    cfg.eval.at = (0.5, 1.0)
    cfg.eval.velocity_skip_s = 0.1
    cfg.eval.push_interval_s = 0.15
    return cfg


def test_a_whole_velocity_evaluation_writes_its_figures_at_the_last_point(velocity_cfg, tmp_path):
    from torch.utils.tensorboard import SummaryWriter

    entry = get_task(VELOCITY_TASK)
    evaluator = Evaluator(entry.task_class, velocity_cfg, "cpu")
    assert list(evaluator.velocity_tasks) == ["nominal", "randomised", "push"]
    assert evaluator.velocity_tasks["randomised"] is evaluator.task
    assert [type(e).__name__ for e in evaluator.velocity_tasks["nominal"].events.reset_events] == ["start_state"]
    push_task = evaluator.velocity_tasks["push"]
    assert [type(e).__name__ for e, _ in push_task.events.interval_events] == ["push_base"]
    evaluator.log_dir = tmp_path
    evaluator.plan(0, 4)  # points after iterations 1 and 3
    torch.manual_seed(0)
    policy = torch.nn.Linear(evaluator.task.get_observations()["policy"].shape[1], evaluator.task.num_actions)
    act = lambda obs: 0.1 * policy(obs["policy"])  # noqa: E731
    writer = SummaryWriter(str(tmp_path))
    with torch.no_grad():
        early = evaluator.run(act, 1, env_steps=10, train_time_s=1.0, writer=writer)
        last = evaluator.run(act, 3, env_steps=20, train_time_s=2.0, writer=writer)
    writer.close()
    assert "velocity" not in early and "velocity:" not in eval_line(early)  # only at the last point

    evals = read_evals(tmp_path)
    assert [e["iteration"] for e in evals] == [1, 3] and "velocity" not in evals[0]
    v = evals[1]["velocity"]
    assert v == json.loads(json.dumps(last["velocity"]))
    assert v["skip_s"] == 0.1 and v["grid"]["vx"] == list(GRID_VX)
    for name in ("nominal", "randomised", "push"):
        s = v[name]
        assert s["episodes"] == 6
        assert 0.0 <= s["fall_ci_low"] <= s["fall_share"] <= s["fall_ci_high"] <= 1.0
        assert s["survival_ci_low"] <= s["survival"] <= s["survival_ci_high"]
        assert set(s["track_rms"]) == {"vx", "vy", "wz"} and all(x >= 0 for x in s["track_rms"].values())
        assert 0 < s["counted_steps"] <= 6 * (40 - 10) and s["power_w"] > 0
        assert s["commands_seen"] <= 6 and len(s["by_command"]) == s["commands_seen"]
    assert v["randomised"]["track_rms"] != v["push"]["track_rms"]  # the same worlds but for the pushes
    # The small action barely moves the robot: its error is about the held commands themselves.
    held = torch.tensor([COMMAND_GRID[c] for c in grid_assignment(6).tolist()])
    for axis, want in zip(("vx", "vy", "wz"), held.pow(2).mean(0).sqrt().tolist()):
        assert v["nominal"]["track_rms"][axis] == pytest.approx(want, abs=0.1), axis

    # Each set's command term held the grid for the episode and let go after.
    command, _ = grid_commands(6, "cpu")
    for task in evaluator.velocity_tasks.values():
        term = task.commands.terms["base_velocity"]
        assert term.holds and torch.equal(term.holds[-1], command)
        assert term.held is None and term.releases >= 1
    assert evaluator.task.commands.terms["base_velocity"].draws_while_held > 0  # held through resets and timers

    line = eval_line(last)
    assert "| velocity: rms vx" in line and " on | push " in line and " W" in line
    acc = tensorboard_events(tmp_path)
    tags = acc.Tags()["scalars"]
    for tag in ("Eval/velocity/nominal/track_rms/vx", "Eval/velocity/randomised/fall_share",
                "Eval/velocity/push/survival", "Eval/velocity/nominal/power_w", "Eval/velocity/push/fall_ci_high"):
        assert tag in tags, tag
    assert [e.step for e in acc.Scalars("Eval/velocity/nominal/track_rms/wz")] == [3]
    assert [e.step for e in acc.Scalars("Eval/task_return")] == [1, 3]


def test_the_evaluation_worlds_take_the_training_curricula(velocity_cfg):
    from lap_warp.task_cfg import CurriculumTermCfg

    cfg = copy.deepcopy(velocity_cfg)
    cfg.eval.velocity, cfg.eval.num_envs = "off", 2
    cfg.curriculum = {"speed": CurriculumTermCfg("command_range", {"start": 0.5, "threshold": 10.0})}  # never widens
    evaluator = Evaluator(get_task(VELOCITY_TASK).task_class, cfg, "cpu")
    scale = lambda: float(evaluator.task.commands.terms["velocity"].scale)  # noqa: E731
    assert scale() == 0.5
    training = SimpleNamespace(curriculum=SimpleNamespace(state_dict=lambda: {"speed": {"scale": 0.8}}))
    act = lambda obs: torch.zeros(2, evaluator.task.num_actions)  # noqa: E731
    evaluator.run(act, 0, env_steps=1, train_time_s=1.0, training_task=training)
    assert scale() == pytest.approx(0.8)  # the commands of the range the policy trains on now


def test_velocity_off_builds_no_extra_worlds(velocity_cfg):
    cfg = copy.deepcopy(velocity_cfg)
    cfg.eval.velocity = "off"
    cfg.eval.num_envs = 2
    evaluator = Evaluator(get_task(VELOCITY_TASK).task_class, cfg, "cpu")
    assert evaluator.velocity_tasks == {} and not evaluator.velocity_due(0)


# ------------------------------------------------------------------ the deploy runner's report
def test_the_deploy_runners_velocity_report_of_constructed_steps():
    from lap_warp.tools.deploy_mujoco import velocity_report

    steps, dt = 6, 0.5
    vel_b = np.zeros((steps, 2, 3))
    vel_b[:, :, 0] = 0.4  # forward 0.4 m/s against 0.5 commanded: error 0.1
    vel_b[:, 1, 2] = 0.3  # world 1 turns at 0.3 rad/s against 0
    vel_b[:2] = 9.0  # the first second: left out
    vel_w = np.zeros((steps, 2, 2))
    vel_w[:, :, 0] = 0.4
    record = {"base_vel_b": vel_b, "base_vel_w": vel_w, "power": np.full((steps, 2), 20.0)}
    commands = np.tile([0.5, 0.0, 0.0], (steps, 1))
    commands[5] = 0.0  # the last step stands: its power counts, not toward the cost of transport
    r = velocity_report(record, ["vx_b", "vy_b", "wz"], commands, dt, weight=100.0, skip_s=1.0)
    assert r["steps_counted"] == 4 and r["untracked"] == []
    want_vx = math.sqrt((3 * 2 * 0.01 + 2 * 0.16) / 8)  # three steps at 0.5 commanded, one standing
    assert r["track_rms"]["vx_b"] == pytest.approx(want_vx)
    assert r["track_rms"]["vy_b"] == 0.0 and r["track_rms"]["wz"] == pytest.approx(math.sqrt(0.09 / 2))
    assert r["power_w"] == pytest.approx(20.0)
    assert r["cost_of_transport"] == pytest.approx(20.0 / (100.0 * 0.4))
    world = velocity_report(record, ["vx_w", "vy_w"], commands[:, :2], dt, weight=100.0, skip_s=1.0)
    assert set(world["track_rms"]) == {"vx_w", "vy_w"} and world["track_rms"]["vx_w"] == pytest.approx(want_vx)
    assert velocity_report(record, [], commands[:, :0], dt, 100.0, 1.0) is None  # no command: nothing to track
