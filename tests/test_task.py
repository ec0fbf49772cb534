import math

import pytest
import torch

from lap_warp.errors import LapWarpError
from lap_warp.mdp.reward_manager import RewardManager, available_terms, reward_term
from lap_warp.registry import get_task
from lap_warp.task_cfg import RewardTermCfg
from tasks.a1_flat import A1Flat


def test_observations_finite_and_shaped(fresh_a1, zero_action):
    obs, reward, done, extras = fresh_a1.step(zero_action)
    assert obs["policy"].shape == (fresh_a1.num_envs, 37)
    assert obs["critic"].shape == (fresh_a1.num_envs, 41)
    assert torch.isfinite(obs["policy"]).all() and torch.isfinite(obs["critic"]).all()
    assert reward.shape == (fresh_a1.num_envs,) and "time_outs" in extras


def test_critic_foot_forces_start_each_episode_at_zero(fresh_a1, zero_action):
    """A world's contact forces come from its physics steps, never from the episode before."""
    task = fresh_a1
    for _ in range(20):  # settle on the feet
        obs, *_ = task.step(zero_action)
    standing = obs["critic"][:, -4:]
    assert (standing.sum(-1) > 0.5).all()  # most of the weight on the feet
    task.sim.qpos[0, 2] = 0.1  # world 0 falls and starts again
    obs, *_ = task.step(zero_action)
    assert task.episode_steps[0] == 0 and (task.episode_steps[1:] > 0).all()
    assert torch.equal(obs["critic"][0, -4:], torch.zeros(4))
    assert (obs["critic"][1:, -4:].sum(-1) > 0.5).all()
    obs, *_ = task.step(zero_action)
    assert obs["critic"][0, -4:].sum() > 0  # its first physics step brings them back


def test_reward_weights_applied_and_zero_terms_skipped(fresh_a1, zero_action):
    task = fresh_a1
    tracking = RewardTermCfg("planar_velocity_tracking", 0.5, {"sharpness": 5.0})
    manager = RewardManager(task, {"task": tracking, "alive": 0.0, "torque_l2": -2.0})
    assert set(manager.weights) == {"task", "torque_l2"}  # zero weight: not evaluated
    task.step(zero_action + 0.3)
    valid = torch.ones(task.num_envs, dtype=torch.bool)
    total = manager.compute(valid)
    from lap_warp.mdp import rewards

    # "torque_l2" is a generic term, evaluated on the task's robot: sum of the squared commands.
    expected = 0.5 * rewards.planar_velocity_tracking(task, task.robot, 5.0) - 2.0 * rewards.torque_l2(task, task.robot)
    torch.testing.assert_close(rewards.torque_l2(task, task.robot), task.applied_action.square().sum(-1))
    torch.testing.assert_close(total, expected)
    assert "alive" not in manager.terms


def test_a_term_after_the_clip_is_a_penalty_the_clip_does_not_hide(fresh_a1, zero_action, monkeypatch):
    task = fresh_a1
    task.step(zero_action + 0.3)
    valid = torch.ones(task.num_envs, dtype=torch.bool)
    fell = torch.zeros(task.num_envs, dtype=torch.bool)
    fell[0] = True
    monkeypatch.setattr(type(task), "terminated", property(lambda self: fell), raising=False)
    monkeypatch.setattr(task.cfg, "positive_reward", True)
    terms = {"torque_l2": -100.0, "fall": RewardTermCfg("fell", -10.0, after_clip=True)}
    clipped = RewardManager(task, terms).compute(valid)  # the torques alone sum below 0: clipped to 0
    torch.testing.assert_close(clipped, torch.where(fell, -10.0, 0.0))
    terms["fall"] = RewardTermCfg("fell", -10.0)  # inside the clip: the fall costs nothing
    torch.testing.assert_close(RewardManager(task, terms).compute(valid), torch.zeros(task.num_envs))


def test_unknown_reward_term_rejected(fresh_a1):
    with pytest.raises(LapWarpError, match=r"unknown reward term.*'speed'.*available.*planar_velocity_tracking"):
        RewardManager(fresh_a1, {"speed": 1.0})
    with pytest.raises(LapWarpError, match=r"rewards.task: bad parameters \{'sharp': 5.0\}.*planar_velocity_tracking"):
        RewardManager(fresh_a1, {"task": RewardTermCfg("planar_velocity_tracking", 1.0, {"sharp": 5.0})})
    with pytest.raises(LapWarpError, match=r"rewards.lazy: bad parameters.*planar_velocity_tracking"):  # weight 0 too
        RewardManager(fresh_a1, {"lazy": RewardTermCfg("planar_velocity_tracking", 0.0, {"sharp": 5.0})})


def test_subclass_adds_and_overrides_terms():
    class Custom(A1Flat):
        @reward_term
        def upright(self):
            return torch.ones(self.num_envs)

    class Override(Custom):
        def upright(self):  # overriding keeps it a term
            return torch.zeros(self.num_envs)

    assert set(available_terms(Custom)) == {"upright"}
    assert available_terms(Override)["upright"] is Override.upright


def test_a_method_replaces_the_function_of_its_name_and_the_table_says_so():
    class Still(A1Flat):
        @reward_term
        def task(self):
            return torch.full((self.num_envs,), 0.5)

    cfg = get_task("a1_flat").make_cfg()
    cfg.env.num_envs = 2
    task = Still(cfg, "cpu")
    assert task.rewards.terms["task"]().tolist() == [0.5, 0.5]
    assert "method Still.task (replaces planar_velocity_tracking)" in task.rewards.table()


def test_configured_and_generic_terms(fresh_a1):
    from lap_warp.mdp import rewards

    manager = RewardManager(fresh_a1, {"alive": 1.0, "joint_vel_l2": -0.1, "task": fresh_a1.cfg.rewards["task"]})
    torch.testing.assert_close(manager.terms["task"](), rewards.planar_velocity_tracking(fresh_a1, fresh_a1.robot, 5.0))
    torch.testing.assert_close(manager.terms["joint_vel_l2"](), rewards.joint_vel_l2(fresh_a1, fresh_a1.robot))
    assert "planar_velocity_tracking(sharpness=5.0)" in manager.table()


def test_task_reward_formula(fresh_a1):
    task = fresh_a1
    task.sim.qvel[:, 0] = 0.23
    task.sim.qvel[:, 1] = torch.tensor([0.0, 0.1, 0.2, 0.3])
    expected = torch.exp(-5.0 * torch.tensor([0.0, 0.1, 0.2, 0.3]))
    torch.testing.assert_close(task.rewards.terms["task"](), expected)


def test_falls_terminate(fresh_a1, zero_action):
    task = fresh_a1
    task.sim.qpos[0, 2] = 0.1  # torso below 0.19 m
    half = 0.5 * 0.35  # rolled 0.35 rad > 0.2793
    task.sim.qpos[1, 3:7] = torch.tensor([math.cos(half), math.sin(half), 0.0, 0.0])
    task.sim.forward()
    _, _, done, extras = task.step(zero_action)
    assert done[0] and done[1]
    assert not extras["time_outs"][0] and not extras["time_outs"][1]
    assert task.terminated[0] and task.terminated[1]
    assert task.episode_steps[0] == 0  # reset inside step


def test_time_outs_are_flagged_not_terminations(fresh_a1, zero_action):
    task = fresh_a1
    task.episode_length_buf[:] = task.max_episode_length - 1
    _, _, done, extras = task.step(zero_action)
    standing = ~task.terminated
    assert standing.any()
    assert torch.equal(extras["time_outs"], standing)
    assert done.all()
    assert (task.episode_length_buf == 0).all()


def test_nonfinite_worlds_reset_others_run_on(fresh_a1, zero_action):
    task = fresh_a1
    for _ in range(2):
        task.step(zero_action)
    task.pop_episode_log()
    steps_before = task.episode_steps.clone()
    task.sim.qvel[1, 7] = float("nan")
    task.sim.qpos[2, 0] = float("inf")
    obs, reward, done, _ = task.step(zero_action)
    assert torch.isfinite(task.sim.qpos).all() and torch.isfinite(task.sim.qvel).all()
    assert torch.isfinite(obs["policy"]).all() and torch.isfinite(reward).all()
    assert done[1] and done[2]
    assert task.episode_steps[1] == 0 and task.episode_steps[2] == 0
    for i in (0, 3):
        if not done[i]:
            assert task.episode_steps[i] == steps_before[i] + 1
    assert task.pop_episode_log()["Episode/nonfinite_reset"].item() == 2
    task.step(zero_action)  # and the batch goes on
    assert torch.isfinite(task.sim.qpos).all()


def test_world_out_of_constraint_rows_is_reset_and_counted():
    """njmax too small for one world: that world starts again (its physics
    dropped constraints), the others run on, and training does not stop."""
    from tests.conftest import make_task

    task = make_task("a1_flat", num_envs=3, sim={"njmax": 60}, env={"capacity_check_interval": 1})
    zero = torch.zeros(3, task.num_actions)
    task.step(zero)
    assert not task.capacity_overflow.any()  # standing: about 36 rows each
    task.pop_episode_log()
    task.sim.qpos[1, 2] = 0.1  # lying on the floor: about 96 rows
    steps_before = task.episode_steps.clone()
    _, reward, done, extras = task.step(zero)  # the capacity check runs in this step too
    assert task.capacity_overflow.tolist() == [False, True, False]
    assert done[1] and task.terminated[1] and not extras["time_outs"][1] and reward[1] == 0.0
    assert task.episode_steps[1] == 0 and (task.sim.overflow[1] & 1) == 0  # flags cleared by its reset
    assert not done[0] and task.episode_steps[0] == steps_before[0] + 1
    log = task.pop_episode_log()
    assert log["Episode/capacity_reset"].item() == 1 and log["Episode/fall"].item() == 0.0
    task.sim.qpos[2, 2] = 0.1
    task.sim.step()  # the physics alone, no task to reset the world
    task.sim.check_capacity(worlds=False)  # the shared contact pool is fine
    with pytest.raises(LapWarpError, match="sim.njmax"):
        task.sim.check_capacity()  # a caller that does not reset the world is told


def test_episode_log_means(fresh_a1, zero_action):
    task = fresh_a1
    task.pop_episode_log()
    task.episode_length_buf[:] = task.max_episode_length - 1
    task.step(zero_action)
    log = task.pop_episode_log()
    assert log["Episode/count"].item() == task.num_envs
    assert 0.0 <= log["Episode_Metric/task_per_step"].item() <= 1.0


def test_rollout_means_cover_every_world_and_step(fresh_a1, zero_action):
    task = fresh_a1
    task.pop_episode_log()
    values = []
    for _ in range(3):
        task.step(zero_action)
        values.append(task.rewards.last_values["task"].mean())
    log = task.pop_episode_log()
    torch.testing.assert_close(log["Rollout/task_per_step"], torch.stack(values).mean())
    assert "Rollout/style_per_step" in log  # monitored, not rewarded
    assert "Rollout/task_per_step" not in task.pop_episode_log()  # started afresh


def test_episode_logger_means_of_ended_episodes():
    from lap_warp.learn.episode_log import EpisodeLogger
    from lap_warp.learn.rl import runner_dict
    from lap_warp.task_cfg import RunnerCfg

    log = EpisodeLogger(log_dir=None, cfg=runner_dict(RunnerCfg()), env_cfg={}, num_envs=3,
                        is_distributed=False, gpu_world_size=1, gpu_global_rank=0, device="cpu")
    log.writer = object()  # as when logging is on
    rewards = torch.tensor([1.0, 2.0, 3.0])
    for dones in ([0, 0, 0], [1, 0, 0], [0, 0, 1], [1, 0, 0]):
        log.process_env_step(rewards, torch.tensor(dones), {})
    log.flush_ended()
    # world 0 ended after 2 steps (return 2), then after 2 more (2); world 2 after 3 steps (9)
    assert list(log.rewbuffer) == [pytest.approx((2 + 2 + 9) / 3)]
    assert list(log.lenbuffer) == [pytest.approx((2 + 2 + 3) / 3)]
    log.flush_ended()  # nothing ended since: the means stand
    assert list(log.rewbuffer) == [pytest.approx(13 / 3)]
    assert log.cur_reward_sum.tolist() == [0.0, 8.0, 3.0]


def test_a_time_out_term_ends_episodes_as_time_outs_not_falls():
    from lap_warp.task_cfg import TermCfg

    cfg = get_task("a1_flat").make_cfg()
    cfg.env.num_envs = 2
    cfg.terminations["too_low"] = TermCfg("base_below", params={"min_height": 10.0}, time_out=True)
    task = A1Flat(cfg, "cpu")
    _, _, done, extras = task.step(torch.zeros(2, task.num_actions))
    assert done.all() and extras["time_outs"].all() and not task.terminated.any()
    cfg.terminations["too_low"].time_out = False
    task = A1Flat(cfg, "cpu")
    _, _, done, extras = task.step(torch.zeros(2, task.num_actions))
    assert done.all() and task.terminated.all() and not extras["time_outs"].any()


def test_a_subclass_overriding_the_old_private_reset_is_told_its_new_name():
    with pytest.raises(LapWarpError, match="overrides _reset, which is now the public hook reset_worlds"):
        class Old(A1Flat):  # noqa: F841
            def _reset(self, mask, keep_place=True):
                pass
    with pytest.raises(LapWarpError, match="overrides sample_start_states, which 0.3.0 replaced by the start state's "
                                           r"event term \(events.start_state"):
        class Older(A1Flat):  # noqa: F841
            def sample_start_states(self):
                pass


def test_a_command_term_resamples_on_its_interval_and_its_parameters_are_checked():
    from lap_warp.task_cfg import CommandTermCfg

    cfg = get_task("a1_flat").make_cfg()
    cfg.env.num_envs = 4
    cfg.commands["velocity"] = CommandTermCfg("planar_velocity", {"speed": 0.5, "any_direction": True},
                                              resampling_s=(0.02, 0.02))  # every second control step
    task = A1Flat(cfg, "cpu")
    seen = [task.command_dir.clone()]
    for _ in range(4):
        task.step(torch.zeros(4, task.num_actions))
        seen.append(task.command_dir.clone())
    changed = [not torch.equal(a, b) for a, b in zip(seen, seen[1:])]
    assert changed == [False, True, False, True]  # drawn anew at steps 2 and 4, between resets
    torch.testing.assert_close(task.command_vel_w.norm(dim=-1), torch.full((4,), 0.5))
    cfg.commands["velocity"] = CommandTermCfg("planar_velocity", {"sped": 0.5})
    with pytest.raises(LapWarpError, match=r"commands.velocity: bad parameters \{'sped': 0.5\}"):
        A1Flat(cfg, "cpu")


def test_events_friction_at_resets_and_pushes_on_an_interval():
    from lap_warp.task_cfg import EventTermCfg

    cfg = get_task("a1_flat").make_cfg()
    cfg.env.num_envs = 4
    cfg.events |= {"friction": EventTermCfg("foot_friction", params={"scale_range": [0.5, 0.6]}),
                   "push": EventTermCfg("push_base", "interval", (0.02, 0.02), {"velocity": 2.0})}
    task = A1Flat(cfg, "cpu")
    friction = task.sim.geom_friction[:, task._foot_geom_index, 0] / task._base_friction[task._foot_geom_index]
    assert ((friction >= 0.5) & (friction <= 0.6)).all() and friction[:, 0].unique().numel() == 4  # per world
    zero = torch.zeros(4, task.num_actions)
    task.step(zero)
    calm = task.base_lin_vel_w[:, :2].abs().max()
    task.step(zero)  # the push's time is up: every base is kicked by up to 2 m/s
    assert task.base_lin_vel_w[:, :2].abs().max() > 5 * calm
    cfg.events = {"push": EventTermCfg("push_base", "sometimes", None, {"velocity": 1.0})}
    with pytest.raises(LapWarpError, match=r"events.push.mode must be one of \['startup', 'reset', 'interval'\]"):
        A1Flat(cfg, "cpu")


def test_the_command_range_curriculum_widens_as_tracking_passes_its_threshold():
    from lap_warp.task_cfg import CurriculumTermCfg

    cfg = get_task("a1_flat").make_cfg()
    cfg.env.num_envs = 4
    cfg.curriculum = {"speed": CurriculumTermCfg("command_range", {"start": 0.5, "step": 0.25, "threshold": 0.0})}
    task = A1Flat(cfg, "cpu")
    everything = torch.ones(4, dtype=torch.bool)
    torch.testing.assert_close(task.command_vel_w.norm(dim=-1), torch.full((4,), 0.23 * 0.5))  # starts at half
    task.reset_worlds(everything)  # no episode has ended yet: nothing to judge by
    torch.testing.assert_close(task.command_vel_w.norm(dim=-1), torch.full((4,), 0.23 * 0.5))
    for expected in (0.75, 1.0, 1.0):  # each judged episode tracked above 0: wider, up to the whole range
        task.step(torch.zeros(4, task.num_actions))
        task.reset_worlds(everything)
        torch.testing.assert_close(task.command_vel_w.norm(dim=-1), torch.full((4,), 0.23 * expected))
    cfg.curriculum["speed"].params = {"start": 0.5, "threshold": 2.0}  # a tracking reward never reaches 2
    task = A1Flat(cfg, "cpu")
    task.step(torch.zeros(4, task.num_actions))
    task.reset_worlds(everything)
    torch.testing.assert_close(task.command_vel_w.norm(dim=-1), torch.full((4,), 0.23 * 0.5))
    cfg.curriculum["speed"].params = {"reward": "speedy"}
    with pytest.raises(LapWarpError, match="has no reward term 'speedy'"):
        A1Flat(cfg, "cpu")


def test_the_start_state_is_a_reset_event_run_first_and_set_like_any_term():
    from lap_warp.config import merge, parse_overrides
    from lap_warp.task_cfg import EventTermCfg, start_state_event

    cfg = get_task("a1_flat").make_cfg()
    cfg.env.num_envs = 4
    # A push at resets, listed before a start state without noise: the push still acts on the start.
    cfg.events = {"push": EventTermCfg("push_base", params={"velocity": 1.0})} | start_state_event(
        joint_pos_noise=0.0, joint_vel_noise=0.0, height_noise=0.0, rpy_noise=0.0, lin_vel_noise=0.0, ang_vel_noise=0.0)
    task = A1Flat(cfg, "cpu")
    torch.testing.assert_close(task.joint_pos, task.robot.standing_joint_pos.expand(4, -1), rtol=0, atol=0)
    torch.testing.assert_close(task.base_pos_w[:, 2], torch.full((4,), task.robot.cfg.standing_height))
    kick = task.base_lin_vel_w[:, :2]
    assert (kick.abs() <= 1.0).all() and (kick.abs() > 0).all()
    # Its parameters are reached like any term's (--set, YAML).
    cfg = merge(get_task("a1_flat").make_cfg(), parse_overrides(["events.start_state.params.joint_pos_noise=0.3"]))
    cfg.env.num_envs = 4
    task = A1Flat(cfg, "cpu")
    assert task.events.terms["start_state"].joint_pos_noise == 0.3
    spread = (task.joint_pos - task.robot.standing_joint_pos).abs().max()
    assert 0.1 < spread <= 0.3
    cfg.events["start_state"].params["root_half_length"] = 0.5
    with pytest.raises(LapWarpError, match="root_half_length lifts the body the robots hang from"):
        A1Flat(cfg, "cpu")
    with pytest.raises(LapWarpError, match="start_state_event: unknown parameters \\['joint_noise'\\]"):
        start_state_event(joint_noise=0.1)


def test_a_config_naming_a_moved_key_is_told_where_it_went():
    from lap_warp.config import check_moved, merge
    from lap_warp.task_cfg import TaskCfg

    with pytest.raises(LapWarpError, match="config key 'init_state' has moved to events.start_state.params"):
        merge(TaskCfg(), {"init_state": {"joint_pos_noise": 0.2}})
    with pytest.raises(LapWarpError, match="config key 'env.phase_cycle' has moved to commands.phase"):
        merge(TaskCfg(), {"env": {"phase_cycle": 80}})
    cfg = TaskCfg()
    check_moved(cfg)
    cfg.env.phase_cycle = 22  # in Python, the old name would be set and read by nothing
    with pytest.raises(LapWarpError, match="config key 'env.phase_cycle' has moved to commands.phase"):
        check_moved(cfg)
