"""The built-in tasks, registered by name: each a task class and a config
function of the modules beside this one, referred to by ``module:attr`` and
imported only when the task is built (``lap_warp.registry``). lap-warp's
entry point ``lap_warp.tasks`` (pyproject.toml) names this package."""

from lap_warp.registry import register_task


def _a1(name: str, description: str, **kwargs) -> None:
    register_task(name, "tasks.a1_flat:A1Flat", "tasks.a1_flat:a1_flat_cfg", description, kwargs)


# The paper's A1 task at 0.23 m/s, its methods and baselines.
_a1("a1_flat", "A1 at 0.23 m/s, torque control (PPO)")
_a1("a1_flat_style", "A1 at 0.23 m/s, torque control, style reward", style=True)
_a1("a1_flat_position", "A1 at 0.23 m/s, joint targets through PD (baseline)", position=True)
_a1("a1_flat_position_latent", "A1 at 0.23 m/s, joint targets through a joint-position prior (baseline)",
    position=True, latent=True)
_a1("a1_flat_resrl_style", "A1 at 0.23 m/s, torque + PD guidance toward the demo decaying over half "
    "the budget, style reward (baseline)", style=True, residual_pd=True)
_a1("a1_flat_reftorque_style", "A1 at 0.23 m/s, torque biased by the standing hold's, style reward (baseline)",
    style=True, reference_torques=True)
_a1("a1_flat_latent", "A1 at 0.23 m/s, latent prior", latent=True, style=False, full_action_weight=0.1)
_a1("a1_flat_latent_style", "A1 at 0.23 m/s, latent prior + style reward", latent=True, style=True,
    full_action_weight=0.1)
# Transfer tasks: the prior and demo of the 0.23 m/s trot (tasks.a1_flat.BASE_SPEED), other targets; w as in the paper.
for _name, _kwargs, _w, _what in (
    ("a1_flat_x2", {"speed": 2 * 0.23}, 0.1, "0.46 m/s"),
    ("a1_flat_x3", {"speed": 3 * 0.23}, 0.3, "0.69 m/s"),
    ("a1_flat_x4", {"speed": 4 * 0.23}, 0.5, "0.92 m/s"),
    ("a1_anydir", {"any_direction": True}, 0.2, "0.23 m/s in any direction"),
):
    _a1(_name, f"A1 at {_what}, torque control (PPO)", **_kwargs)
    _a1(f"{_name}_style", f"A1 at {_what}, torque control, style reward", style=True, **_kwargs)
    _a1(f"{_name}_latent", f"A1 at {_what}, latent prior", latent=True, full_action_weight=_w, **_kwargs)
    _a1(f"{_name}_latent_style", f"A1 at {_what}, latent prior + style reward", latent=True, style=True,
        full_action_weight=_w, **_kwargs)

# The paper's H1 task and its expert.
for _suffix, _kwargs, _what in (("", {}, "torque control (PPO)"), ("_style", {"style": True}, "torque control, style reward"),
                                ("_latent", {"latent": True}, "latent prior"),
                                ("_latent_style", {"latent": True, "style": True}, "latent prior + style reward")):
    register_task(f"h1_walk{_suffix}", "tasks.h1_walk:H1Walk", "tasks.h1_walk:h1_walk_cfg", f"H1 at 1.25 m/s, {_what}",
                  _kwargs)
register_task("h1_expert", "tasks.h1_walk:H1Expert", "tasks.h1_walk:h1_expert_cfg",
              "H1 walking expert: joint targets through PD, gait rewards")

# Two A1s carrying a rod.
for _suffix, _kwargs, _what in (
    ("", {}, "two A1s carrying a rod to a target, torque control (PPO)"),
    ("_style", {"style": True}, "two A1s and a rod, style reward"),
    ("_latent", {"latent": True}, "two A1s and a rod, latent prior per robot"),
    ("_latent_style", {"latent": True, "style": True}, "two A1s and a rod, latent prior + style reward"),
):
    register_task(f"a1x2_rod{_suffix}", "tasks.a1x2_rod:A1x2Rod", "tasks.a1x2_rod:rod_cfg", _what, _kwargs)

# The Gymnasium systems.
for _system, _class, _title in (("halfcheetah", "HalfCheetah", "Gymnasium HalfCheetah"),
                                ("ant", "Ant", "Gymnasium Ant"), ("humanoid", "Humanoid", "Gymnasium Humanoid")):
    for _suffix, _kwargs, _what in (("", {}, "torque control (PPO)"), ("_latent", {"latent": True}, "latent prior"),
                                    ("_latent_style", {"latent": True, "style": True}, "latent prior + style reward")):
        register_task(f"{_system}{_suffix}", f"tasks.gym:{_class}", "tasks.gym:gym_cfg", f"{_title}, {_what}",
                      {"system": _system, **_kwargs})
register_task("humanoid_expert", "tasks.gym:HumanoidExpert", "tasks.gym:humanoid_expert_cfg",
              "Gymnasium Humanoid expert: benchmark reward + a 22-step two-foot contact schedule")
