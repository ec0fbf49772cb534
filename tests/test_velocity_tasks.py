"""The velocity-command tasks: the body_velocity command, the velocity reward and observation
terms, and every task built, stepped and (a1_velocity) trained on the CPU."""

from __future__ import annotations

import copy
import math
from types import SimpleNamespace

import pytest
import torch

from lap_warp.errors import LapWarpError
from lap_warp.math_utils import quat_rotate_inverse, quat_to_rpy, rpy_to_quat
from lap_warp.mdp import observations as obs_terms
from lap_warp.mdp import rewards
from lap_warp.mdp.commands import body_velocity
from tests.conftest import make_task

VELOCITY_TASKS = ("a1_velocity", "a1_velocity_latent", "a1_velocity_latent_style", "a1_velocity_position",
                  "h1_velocity", "h1_velocity_latent")
# What no robot senses: the actor must see none of these.
FORBIDDEN = {"base_height", "base_quat", "base_lin_vel", "base_lin_vel_b", "dof_vel", "command_velocity",
             "coordinates", "foot_contact_forces"}
RANGES = {"lin_vel_x": (-1.0, 1.0), "lin_vel_y": (-0.5, 0.5), "ang_vel_z": (-1.0, 1.0)}


def stub_task(n: int, yaw: float = 0.0, seed: int = 0):
    """What a command term reads of a task: worlds, a generator, a robot's base orientation."""
    quat = rpy_to_quat(torch.tensor([[0.0, 0.0, yaw]]).expand(n, 3))
    base = SimpleNamespace(quat_w=quat)
    return SimpleNamespace(num_envs=n, device=torch.device("cpu"), generator=torch.Generator().manual_seed(seed),
                           robot=SimpleNamespace(base=base))


def command(n=4000, **params):
    task = stub_task(n)
    term = body_velocity(None, task, **(RANGES | params))
    term.resample(torch.ones(n, dtype=torch.bool))
    return task, term


def test_commands_lie_in_their_ranges_and_a_tenth_stand():
    _, term = command(standing_share=0.1)
    c = term.command
    low, high = torch.tensor([-1.0, -0.5, -1.0]), torch.tensor([1.0, 0.5, 1.0])
    assert ((c >= low) & (c <= high)).all()
    standing = (c == 0).all(-1)
    assert standing.equal(term.is_standing)
    assert 0.08 < standing.float().mean() < 0.12
    moving = c[~standing]
    # Spread over the ranges, not bunched: each reaches near both ends.
    assert (moving.min(0).values < low * 0.95).all() and (moving.max(0).values > high * 0.95).all()
    # A curriculum's scale shrinks every range.
    term.scale = torch.tensor(1 / 3)
    term.resample(torch.ones(4000, dtype=torch.bool))
    assert (term.command.abs() <= high / 3 + 1e-6).all() and (term.command.abs().max(0).values > high / 3 * 0.9).all()


def test_resampling_touches_only_the_worlds_of_the_mask():
    _, term = command(n=8)
    before = term.command.clone()
    mask = torch.tensor([True, False] * 4)
    term.resample(mask)
    assert term.command[~mask].equal(before[~mask]) and not term.command[mask].equal(before[mask])


def test_the_heading_mode_turns_toward_its_heading():
    task, term = command(heading_share=0.5, standing_share=0.0)
    heading = term.is_heading
    assert 0.45 < heading.float().mean() < 0.55
    # The base's yaw is 0: the heading worlds' yaw rate is 0.5 x their heading, within the range.
    expected = (0.5 * term.heading).clamp(-1.0, 1.0)
    torch.testing.assert_close(term.command[heading, 2], expected[heading])
    torch.testing.assert_close(term.command[~heading, 2], term.drawn[~heading, 2])
    # Facing its heading, a world is told not to turn.
    task.robot.base.quat_w = rpy_to_quat(torch.stack((torch.zeros(4000), torch.zeros(4000), term.heading), -1))
    assert term.command[heading, 2].abs().max() < 1e-5
    # The world-frame velocity is the body-frame one turned by the yaw.
    yaw = term.heading[0]
    vx, vy = term.command[0, :2]
    torch.testing.assert_close(term.vel_w[0], torch.stack((vx * torch.cos(yaw) - vy * torch.sin(yaw),
                                                           vx * torch.sin(yaw) + vy * torch.cos(yaw))))


def test_hold_fixes_the_command_everywhere_until_release():
    _, term = command(n=6, standing_share=0.1, heading_share=0.5)
    term.hold([0.5, -0.3, 0.2])
    assert term.command.equal(torch.tensor([[0.5, -0.3, 0.2]]).expand(6, 3))
    term.resample(torch.ones(6, dtype=torch.bool))  # a resampling time that comes while held
    assert term.command.equal(torch.tensor([[0.5, -0.3, 0.2]]).expand(6, 3))
    grid = torch.arange(18, dtype=torch.float32).view(6, 3)
    term.hold(grid)
    assert term.command.equal(grid)
    with pytest.raises(LapWarpError, match=r"\[3\] or \[6, 3\]"):
        term.hold([1.0, 0.0])
    term.release()
    assert not term.command.equal(grid) and (term.command.abs() <= torch.tensor([1.0, 0.5, 1.0])).all()


@pytest.mark.parametrize("params, message", [
    ({"lin_vel_x": (1.0, -1.0)}, "lin_vel_x must be"),
    ({"standing_share": 1.5}, "standing_share must be in"),
    ({"heading_stiffness": -1.0}, "heading_stiffness"),
])
def test_a_bad_command_range_is_one_line(params, message):
    with pytest.raises(LapWarpError, match=message):
        body_velocity(None, stub_task(2), **params)


# ------------------------------------------------------------------------------- rewards
def stub_state(n=3, lin_vel_b=None, ang_vel_b=None, cmd=None, quat=None):
    base = SimpleNamespace(lin_vel_b=lin_vel_b if lin_vel_b is not None else torch.zeros(n, 3),
                           ang_vel_b=ang_vel_b if ang_vel_b is not None else torch.zeros(n, 3),
                           quat_w=quat if quat is not None else torch.tensor([[1.0, 0, 0, 0]]).expand(n, 4))
    velocity = SimpleNamespace(command=cmd if cmd is not None else torch.zeros(n, 3))
    task = SimpleNamespace(num_envs=n, device=torch.device("cpu"), control_dt=0.01,
                           commands=SimpleNamespace(terms={"velocity": velocity}))
    return task, SimpleNamespace(base=base)


def test_tracking_is_one_on_the_command_and_falls_with_the_error():
    cmd = torch.tensor([[0.5, 0.2, 0.3]] * 3)
    v = torch.tensor([[0.5, 0.2, 0.0], [0.0, 0.2, 0.0], [0.5, -0.3, 0.0]])
    w = torch.tensor([[0.0, 0.0, 0.3], [0.0, 0.0, 0.0], [0.0, 0.0, -0.7]])
    task, robot = stub_state(lin_vel_b=v, ang_vel_b=w, cmd=cmd)
    lin = rewards.track_lin_vel_xy_exp(task, robot, std=0.5)
    ang = rewards.track_ang_vel_z_exp(task, robot, std=0.5)
    torch.testing.assert_close(lin, torch.exp(-torch.tensor([0.0, 0.25, 0.25]) / 0.25))
    torch.testing.assert_close(ang, torch.exp(-torch.tensor([0.0, 0.09, 1.0]) / 0.25))
    assert lin[0] == 1.0 and ang[0] == 1.0


def test_the_l2_penalties_are_zero_at_rest_and_grow_with_motion():
    task, robot = stub_state(n=2, lin_vel_b=torch.tensor([[0.3, 0.1, 0.0], [0.0, 0.0, -0.5]]),
                             ang_vel_b=torch.tensor([[0.0, 0.0, 1.0], [0.2, -0.4, 0.0]]),
                             quat=rpy_to_quat(torch.tensor([[0.0, 0.0, 1.0], [0.3, 0.0, 0.0]])))
    torch.testing.assert_close(rewards.lin_vel_z_l2(task, robot), torch.tensor([0.0, 0.25]))
    torch.testing.assert_close(rewards.ang_vel_xy_l2(task, robot), torch.tensor([0.0, 0.2]))
    # Gravity in the base's frame is the world's (0, 0, -1) turned back by the base's orientation.
    quat = torch.nn.functional.normalize(torch.randn(5, 4, generator=torch.Generator().manual_seed(1)), dim=-1)
    torch.testing.assert_close(obs_terms.projected_gravity(task, SimpleNamespace(base=SimpleNamespace(quat_w=quat))),
                               quat_rotate_inverse(quat, torch.tensor([[0.0, 0.0, -1.0]]).expand(5, 3)))
    # Level (whatever the yaw): 0; rolled by 0.3 rad: sin(0.3)^2.
    torch.testing.assert_close(rewards.flat_orientation_l2(task, robot), torch.tensor([0.0, math.sin(0.3) ** 2]))


def test_the_a1_stance_terms_are_zero_standing_and_grow_splayed_or_crouched():
    import robots.a1 as a1
    from lap_warp.registry import get_task

    task, robot = stub_state(n=2)
    standing = torch.tensor(a1.STANDING_JOINT_POS)
    robot.cfg = SimpleNamespace(joint_names=a1.JOINT_NAMES)
    robot.standing_joint_pos = standing
    splayed = standing.clone()
    splayed[[0, 3, 6, 9]] = torch.tensor([0.3, -0.3, 0.6, -0.6])  # the abduction joints
    splayed[1] += 1.0  # a thigh: not one of the named joints
    robot.joint_pos = torch.stack([standing, splayed])
    robot.base.pos_w = torch.tensor([[0.0, 0.0, a1.STANDING_HEIGHT], [0.0, 0.0, 0.23]])
    for name in ("a1_velocity", "a1_velocity_latent_style", "a1_velocity_position", "a1_rough_perceptive"):
        terms = get_task(name).make_cfg().rewards
        hip = terms["hip_deviation"]
        assert hip.weight < 0 and hip.params["joints"] == [f"{leg}_hip_joint" for leg in a1.LEGS]
        torch.testing.assert_close(rewards.joint_deviation_l2(hip, task)(task, robot, **hip.params),
                                   torch.tensor([0.0, 2 * 0.09 + 2 * 0.36]))
        if name.startswith("a1_rough"):  # a height above the origin means nothing over a terrain
            assert "base_height" not in terms
            continue
        height = terms["base_height"]
        assert height.weight < 0 and height.params["target"] == a1.STANDING_HEIGHT
        torch.testing.assert_close(rewards.base_height_l2(task, robot, **height.params), torch.tensor([0.0, 0.04 ** 2]))
    assert not {"hip_deviation", "base_height"} & set(get_task("h1_velocity").make_cfg().rewards)


def test_joint_torques_and_accelerations():
    task, robot = stub_state(n=2)
    task.sim = SimpleNamespace(qfrc_actuator=torch.tensor([[9.0, 1.0, 2.0], [9.0, 0.0, 0.0]]))
    robot.joint_dof_ids = torch.tensor([1, 2])  # the base's coordinate 0 is no joint
    torch.testing.assert_close(rewards.joint_torques_l2(task, robot), torch.tensor([5.0, 0.0]))
    acc = rewards.joint_acc_l2(None, task)
    robot.joint_vel = torch.tensor([[1.0, 1.0], [0.0, 0.0]])
    assert acc(task, robot).equal(torch.zeros(2))  # no state before the first step
    acc.before_step()
    robot.joint_vel = torch.tensor([[1.0, 1.0], [0.01, -0.02]])
    torch.testing.assert_close(acc(task, robot), torch.tensor([0.0, 1.0 + 4.0]))


def test_feet_air_time_pays_at_touch_down_and_only_when_told_to_move():
    task, robot = stub_state(n=2, cmd=torch.tensor([[0.5, 0.0, 0.0], [0.05, 0.0, 0.0]]))
    term = rewards.feet_air_time(None, task)
    values = []
    for step in range(80):  # foot 0 in the air for 0.7 s, then down; foot 1 always down
        up = 1 <= step <= 70
        robot.foot_forces = torch.tensor([[0.0 if up else 50.0, 50.0]] * 2)
        values.append(term(task, robot, threshold=0.5))
    values = torch.stack(values)
    touch_down = values[:, 0].nonzero().flatten().tolist()
    assert touch_down == [71]
    assert values[71, 0] == pytest.approx(0.7 - 0.5, abs=0.011)
    assert values[:, 1].eq(0).all()  # 0.05 m/s: a standing command
    # A short hop costs: touch-down after 0.2 s of air.
    term.reset(torch.tensor([True, True]))
    for step in range(30):
        robot.foot_forces = torch.tensor([[0.0 if 1 <= step <= 20 else 50.0, 50.0]] * 2)
        value = term(task, robot, threshold=0.5)
        if step == 21:
            assert value[0] == pytest.approx(0.2 - 0.5, abs=0.011)


# ------------------------------------------------------------------- on the real task
@pytest.fixture(scope="session")
def velocity_task():
    # Start states without noise: a noisy start may put a foot, and the calf above it, into the floor.
    still = {k: 0.0 for k in ("joint_pos_noise", "joint_vel_noise", "height_noise", "rpy_noise", "lin_vel_noise",
                              "ang_vel_noise")}
    return make_task("a1_velocity", 4, events={"start_state": {"params": still}})


def test_the_curriculum_starts_at_a_third_and_widens_with_good_tracking(velocity_task):
    t = velocity_task  # the first test of the session's task: no episode has ended yet
    term = t.commands.terms["velocity"]
    assert t.commands.velocity is term
    assert float(term.scale) == pytest.approx(1 / 3)
    assert (term.command.abs() <= torch.tensor([1.0, 0.5, 1.0]) / 3 + 1e-6).all()
    start = float(term.scale)
    t.episode_steps.fill_(100)
    t.rewards.episode_sums["task"].fill_(50.0)  # 0.5 a step: not good enough
    t.curriculum.update(torch.ones(t.num_envs, dtype=torch.bool))
    assert float(term.scale) == start
    t.rewards.episode_sums["task"].fill_(95.0)
    t.curriculum.update(torch.ones(t.num_envs, dtype=torch.bool))
    assert float(term.scale) == pytest.approx(start + 0.002)
    t.episode_steps.zero_()
    t.reset_all()


def test_a_checkpoint_keeps_the_curriculum_and_a_resume_goes_on_from_it(velocity_task, tmp_path):
    from lap_warp.config import to_dict
    from lap_warp.learn.rl import RslRlVecEnv, Runner, runner_dict

    t = velocity_task
    term = t.commands.terms["velocity"]
    before = term.scale
    cfg = copy.deepcopy(t.cfg.runner)
    cfg.hidden_dims = (16, 16)
    runner = Runner(RslRlVecEnv(t, to_dict(t.cfg)), runner_dict(cfg), log_dir=None, device="cpu")
    runner.task_name = "a1_velocity"
    term.scale = torch.tensor(0.75)
    assert float(t.curriculum.log()["Curriculum/command_range"]) == 0.75  # TensorBoard follows the range
    runner.save(str(tmp_path / "model_0.pt"))
    state = torch.load(tmp_path / "model_0.pt", weights_only=False)
    assert state["curriculum"] == {"command_range": {"scale": 0.75}}
    term.scale = torch.tensor(1 / 3)  # as a new process's task starts
    runner.load_checkpoint(tmp_path / "model_0.pt")
    assert float(term.scale) == 0.75 and runner.curricula_afresh == []
    # A checkpoint without the state (an older one): the curriculum starts afresh, and the resume says so.
    del state["curriculum"]
    torch.save(state, tmp_path / "model_1.pt")
    term.scale = torch.tensor(1 / 3)
    runner.load_checkpoint(tmp_path / "model_1.pt")
    assert float(term.scale) == pytest.approx(1 / 3) and runner.curricula_afresh == ["command_range"]
    term.scale = before


def test_undesired_contacts_are_none_standing_and_counted_lying_down(velocity_task):
    t = velocity_task
    t.reset_all()
    t.step(torch.zeros(t.num_envs, t.num_actions))
    assert t.rewards.last_values["undesired_contacts"].eq(0).all()  # on its feet
    # Worlds 0 and 1 laid on the floor, level, the trunk's underside 3 mm into it.
    lying = torch.tensor([True, True, False, False])
    qpos = t.sim.qpos.clone()
    qpos[:, 2] = 0.054
    t.sim.reset(lying, qpos, torch.zeros_like(t.sim.qvel))
    _, reward, _, _ = t.step(torch.zeros(t.num_envs, t.num_actions))
    counts = t.rewards.last_values["undesired_contacts"]
    assert (counts[:2] >= 1).all() and counts[2:].eq(0).all()
    assert (counts <= 9).all() and counts.eq(counts.round()).all()  # bodies (trunk, hips, thighs), not contacts
    # The step's reward is the weighted sum clipped at 0 (positive_reward): lying down sums below it.
    total = sum(w * t.rewards.last_values[k] for k, w in t.rewards.weights.items())
    assert (total[:2] < 0).all()
    torch.testing.assert_close(reward, total.clamp(min=0.0))
    t.reset_all()


def test_the_heading_command_is_made_once_per_state_and_draw(velocity_task):
    t = velocity_task
    t.reset_all()
    term = t.commands.terms["velocity"]
    term.heading_share = 1.0  # every world tracks a heading: its yaw rate follows the state
    term.resample(torch.ones(t.num_envs, dtype=torch.bool))
    first = term.command
    assert term.command is first  # the step's readers share one tensor
    t.step(torch.zeros(t.num_envs, t.num_actions))
    after = term.command
    assert after is not first and term.command is after  # a new state: made again, once
    # As made afresh from the state and the draws.
    yaw = quat_to_rpy(t.robot.base.quat_w)[:, 2]
    low, high = term._limits()
    wz = (0.5 * torch.atan2(torch.sin(term.heading - yaw), torch.cos(term.heading - yaw))).clamp(low[2], high[2])
    torch.testing.assert_close(after[:, 2], torch.where(term.is_heading, wz, term.drawn[:, 2]))
    term.resample(torch.ones(t.num_envs, dtype=torch.bool))  # new draws: made again
    assert term.command is not after
    term.scale = term.scale  # a curriculum's new range, too
    again = term.command
    term.scale = term.scale
    assert term.command is not again
    term.heading_share = 0.2
    t.reset_all()


def test_the_observation_terms(velocity_task):
    t = velocity_task
    t.reset_all()
    widths = {name: s.stop - s.start for name, s in t.obs_policy.slices().items()}
    assert widths == {"base_ang_vel": 3, "projected_gravity": 3, "joint_pos": 12, "joint_vel": 12,
                      "last_action": t.num_actions, "command": 3}
    privileged = {name: s.stop - s.start for name, s in t.obs_privileged.slices().items()}
    # The draws: contact friction 1, added mass 1, COM offset 3, motor strength 12 (per joint), latency 1.
    assert privileged == {"base_lin_vel": 3, "base_height": 1, "foot_forces": 4, "randomization": 1 + 1 + 3 + 12 + 1}
    robot = t.robot
    gravity = obs_terms.projected_gravity(t, robot)
    torch.testing.assert_close(gravity.norm(dim=-1), torch.ones(t.num_envs))
    assert (gravity[:, 2] < -0.99).all()  # about level at the start
    assert obs_terms.last_action(t, robot).eq(0).all()  # nothing done yet this episode
    action = torch.full((t.num_envs, t.num_actions), 0.1)
    t.step(action)
    assert obs_terms.last_action(t, robot).equal(action)
    assert obs_terms.velocity_command(t, robot).equal(t.commands.terms["velocity"].command)
    # The body-frame velocity is the world-frame one turned: the same speed.
    torch.testing.assert_close(obs_terms.base_lin_vel_b(t, robot).norm(dim=-1), robot.base.lin_vel_w.norm(dim=-1))
    obs = t.get_observations()
    assert obs["critic"].shape[-1] == obs["policy"].shape[-1] + sum(privileged.values())


@pytest.mark.parametrize("name", VELOCITY_TASKS)
def test_the_actor_sees_only_what_the_robot_senses(name):
    from lap_warp.registry import get_task

    cfg = get_task(name).make_cfg()
    policy = cfg.observations.policy
    assert not FORBIDDEN & {term.func for term in policy.values()}
    sensed = {"base_ang_vel", "projected_gravity", "joint_pos_rel", "joint_vel"}
    assert {term.func for term in policy.values() if term.noise > 0} == sensed
    assert {"base_lin_vel_b", "base_height", "foot_contact_forces"} <= {t.func for t in cfg.observations.privileged.values()}
    assert ("phase" in {term.func for term in policy.values()}) == name.endswith("_style")
    assert cfg.env.num_envs == 4096 and cfg.env.episode_length == 1000


@pytest.mark.parametrize("name", VELOCITY_TASKS)
def test_each_velocity_task_builds_and_steps(name):
    t = make_task(name, 2)
    gen = torch.Generator().manual_seed(0)
    for _ in range(3):
        obs, reward, done, _ = t.step(torch.randn(2, t.num_actions, generator=gen).clamp(-1, 1))
    assert torch.isfinite(obs["policy"]).all() and torch.isfinite(obs["critic"]).all() and torch.isfinite(reward).all()
    assert obs["policy"].shape == (2, sum(s.stop - s.start for s in t.obs_policy.slices().values()))
    assert set(t.rewards.terms) >= {"task", "track_ang_vel", "feet_air_time", "undesired_contacts", "style"}


def test_a1_velocity_trains_two_iterations(tmp_path):
    from lap_warp.cli import run_training

    run = run_training(["--task", "a1_velocity", "--device", "cpu", "--num_envs", "4", "--max_iterations", "2",
                        "--log_root", str(tmp_path), "--set", "runner.num_steps_per_env=4",
                        "runner.hidden_dims=[16, 16]", "eval.num_envs=0"])
    state = torch.load(run / "model_1.pt", weights_only=False)
    assert state["iter"] == 1 and state["infos"]["task"] == "a1_velocity"
    # Played without its randomisation (--no_randomization: the start state's event alone), the critic
    # sees fewer privileged inputs (no draws): the policy loads and acts as trained, the whole runner
    # (a resume) is refused in one line.
    from lap_warp.cli import resolve_task_cfg
    from lap_warp.learn.rl import load_runner
    from lap_warp.learn.train_args import parse_args

    args = parse_args(["--task", "a1_velocity", "--device", "cpu", "--num_envs", "2", "--no_randomization",
                       "--set", "runner.hidden_dims=[16, 16]"])
    _, task_class, cfg, _ = resolve_task_cfg(args, notify=lambda line: None)
    assert list(cfg.events) == ["start_state"]
    task, runner = load_runner(task_class, cfg, "cpu", run / "model_1.pt", "a1_velocity")
    torch.testing.assert_close(runner.alg.actor.state_dict()["mlp.0.weight"], state["actor_state_dict"]["mlp.0.weight"])
    with pytest.raises(LapWarpError, match="does not fit this task's networks"):
        runner.load_checkpoint(run / "model_1.pt")


def test_a_velocity_step_makes_no_host_round_trip(monkeypatch):
    from tests.test_host_sync import host_round_trips

    # Commands redrawn and pushes given inside the steps watched; the style term and the prior too.
    task = make_task("a1_velocity_latent_style", 2, env={"capacity_check_interval": 10**9},
                     commands={"velocity": {"resampling_s": [0.01, 0.02]}},
                     events={"push": {"interval_s": [0.01, 0.02]}})
    gen = torch.Generator().manual_seed(0)
    actions = [3 * torch.randn(2, task.num_actions, generator=gen) for _ in range(4)]
    task.step(actions[0])  # the terms that set themselves up at their first call
    with host_round_trips(monkeypatch) as seen:
        for a in actions[1:]:
            task.step(a)
    assert seen == [], "\n".join(sorted(set(seen)))
