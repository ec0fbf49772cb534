"""The built-in tasks, registered by name: each a task class and a config
function of the modules beside this one, referred to by ``module:attr`` and
imported only when the task is built (``lap_warp.registry``). lap-warp's
entry point ``lap_warp.tasks`` (pyproject.toml) names this package."""

from lap_warp.registry import register_task, register_variants

A1, A1_CFG = "tasks.a1_flat:A1Flat", "tasks.a1_flat:a1_flat_cfg"

# The paper's A1 task at 0.23 m/s, its methods and baselines.
register_variants("a1_flat", A1, A1_CFG, "A1 at 0.23 m/s", latent_kwargs={"full_action_weight": 0.1})
register_task("a1_flat_position", A1, A1_CFG, "A1 at 0.23 m/s, joint targets through PD (baseline)",
              {"position": True})
register_task("a1_flat_position_latent", A1, A1_CFG,
              "A1 at 0.23 m/s, joint targets through a joint-position prior (baseline)", {"position": True, "latent": True})
register_task("a1_flat_resrl_style", A1, A1_CFG, "A1 at 0.23 m/s, torque + PD guidance toward the demo decaying "
              "over half the budget, style reward (baseline)", {"style": True, "residual_pd": True})
register_task("a1_flat_reftorque_style", A1, A1_CFG,
              "A1 at 0.23 m/s, torque biased by the standing hold's, style reward (baseline)",
              {"style": True, "reference_torques": True})
# Transfer tasks: the prior and demo of the 0.23 m/s trot (tasks.a1_flat.BASE_SPEED), other targets; w as in the paper.
for _name, _kwargs, _w, _what in (
    ("a1_flat_x2", {"speed": 2 * 0.23}, 0.1, "0.46 m/s"),
    ("a1_flat_x3", {"speed": 3 * 0.23}, 0.3, "0.69 m/s"),
    ("a1_flat_x4", {"speed": 4 * 0.23}, 0.5, "0.92 m/s"),
    ("a1_anydir", {"any_direction": True}, 0.2, "0.23 m/s in any direction"),
):
    register_variants(_name, A1, A1_CFG, f"A1 at {_what}", _kwargs, latent_kwargs={"full_action_weight": _w})

# The paper's H1 task and its expert.
register_variants("h1_walk", "tasks.h1_walk:H1Walk", "tasks.h1_walk:h1_walk_cfg", "H1 at 1.25 m/s")
register_task("h1_expert", "tasks.h1_walk:H1Expert", "tasks.h1_walk:h1_expert_cfg",
              "H1 walking expert: joint targets through PD, gait rewards")

# Velocity commands (forward, lateral, yaw rate in the body frame), sensed observations, friction and pushes.
A1V, A1V_CFG = "tasks.a1_velocity:A1Velocity", "tasks.a1_velocity:a1_velocity_cfg"
register_variants("a1_velocity", A1V, A1V_CFG, "A1 following a velocity command", latent_kwargs={"full_action_weight": 0.1},
                  suffixes=("", "_latent", "_latent_style"))
register_task("a1_velocity_position", A1V, A1V_CFG,
              "A1 following a velocity command, joint targets through PD", {"position": True})
register_variants("h1_velocity", "tasks.h1_velocity:H1Velocity", "tasks.h1_velocity:h1_velocity_cfg",
                  "H1 following a velocity command", suffixes=("", "_latent"))

# Two A1s carrying a rod, the prior on each robot.
register_variants("a1x2_rod", "tasks.a1x2_rod:A1x2Rod", "tasks.a1x2_rod:rod_cfg", "two A1s carrying a rod to a target")

# The Gymnasium systems.
for _system, _class, _title in (("halfcheetah", "HalfCheetah", "Gymnasium HalfCheetah"),
                                ("ant", "Ant", "Gymnasium Ant"), ("humanoid", "Humanoid", "Gymnasium Humanoid")):
    register_variants(_system, f"tasks.gym:{_class}", "tasks.gym:gym_cfg", _title, {"system": _system},
                      suffixes=("", "_latent", "_latent_style"))
register_task("humanoid_expert", "tasks.gym:HumanoidExpert", "tasks.gym:humanoid_expert_cfg",
              "Gymnasium Humanoid expert: benchmark reward + a 22-step two-foot contact schedule")
