"""Expert demonstration for the A1: an open-loop PD trot in our own simulation.

The paper's A1 demos came from a dataset that is not reachable here; like its
Ant / HalfCheetah experts we use an open-loop position controller instead.
Diagonal leg pairs (FL+RR, FR+RL) move in anti-phase: each thigh follows
``home + A_t sin(2 pi f t + phase)`` and each calf ``home + A_c sin(... +
pi/2)``, so a leg is extended while its foot sweeps backwards (stance) and
flexed while it swings forwards. A PD law at the physics rate (500 Hz) turns
the targets into torques, clipped to the motor limits: the recorded actions
are exactly what the motors applied, i.e. torque / gear in [-1, 1].

Recording: after the gait has settled, one whole cycle is sampled at 100 Hz.
Sample k holds the state at the *start* of control interval k and the mean of
the 500 Hz actions applied during that interval (what a 100 Hz policy would
have to output to reproduce the motion), i.e. state-action pairs.

``--search`` runs a small grid over amplitudes and a left/right amplitude
asymmetry (yaw correction) in one batched simulation and keeps the gait
closest to the target speed that walks straight; without it the tuned
defaults below are used. Deterministic: no random numbers anywhere, and the
physics settings pinned (``EXPERT_SIM``: 10 solver and 20 line-search
iterations, not SimCfg's defaults), so this command makes the committed demo's
arrays again bit for bit (tests/test_demos.py):

    python -m robots.a1.expert --out robots/a1/trot_demo.npz --overwrite

(The committed file's metadata still names the command it was made with
before the expert moved here, ``python -m lap_warp.expert --robot a1``, and
no solver settings: rewriting it would change its checksum, which the priors
fitted on it record.)
"""

from __future__ import annotations

import datetime
import itertools
import math
import time
from dataclasses import asdict, dataclass, replace

import numpy as np
import torch
import warp as wp

from lap_warp.cli_args import run_main
from lap_warp.errors import LapWarpError
from lap_warp.math_utils import quat_to_rpy
from lap_warp.prior.demos import Demonstration, model_checksum, save_demo
from lap_warp.sim import Sim, SimCfg, init_warp
from robots import a1
from robots.expert_cli import expert_main

RECORD_RATE_HZ = 100.0
# The physics the committed demo was recorded with, every setting named rather than taken from
# SimCfg's defaults: those changed since (5 / 10 solver iterations, for the GPU's speed), and at
# them the trot's actions differ from the demo's by up to 0.013. The PD law runs at every physics
# step (decimation 1, 500 Hz).
EXPERT_SIM = SimCfg(timestep=0.002, decimation=1, cone="elliptic", impratio=100.0, iterations=10, ls_iterations=20,
                    tolerance=1e-8)
TARGET_SPEED = 0.23  # m/s, the paper's A1 task speed (v_des = (0.23, 0))
MEASURE_CYCLES = 4  # speed and drift are measured over this many cycles; the demo keeps the first


@dataclass(frozen=True)
class TrotParams:
    """Every number that shapes the gait (all stored in the demo metadata)."""

    freq_hz: float = 2.0  # gait frequency; 2 Hz -> 50 samples per cycle at 100 Hz
    thigh_amp: float = 0.25  # rad (chosen by --search)
    calf_amp: float = 0.2  # rad (chosen by --search)
    calf_lead: float = math.pi / 2  # calf phase ahead of the thigh (rad)
    # Thigh amplitude x (1 + a) on the left legs, x (1 - a) on the right: steers yaw (chosen by --search).
    left_right_asym: float = 0.01
    kp: float = 60.0  # Nm / rad
    kd: float = 1.5  # Nm s / rad
    ramp_s: float = 1.0  # amplitudes grow linearly from 0 over this time
    settle_s: float = 4.0  # run this long before measuring / recording


# Leg phases: FL and RR together, FR and RL half a cycle later.
_LEG_PHASE = {"FR": math.pi, "FL": 0.0, "RR": 0.0, "RL": math.pi}


class TrotController:
    """Batched open-loop trot: one parameter set per world."""

    def __init__(self, joint_names, home, params: list[TrotParams], gear: float):
        n = len(params)
        legs = [name.split("_")[0] for name in joint_names]
        parts = [name.split("_")[1] for name in joint_names]

        def col(name: str) -> torch.Tensor:  # one parameter of every world, as a column [N, 1]
            return torch.tensor([[getattr(p, name)] for p in params], dtype=torch.float64)

        self.home = torch.tensor(home, dtype=torch.float64).expand(n, -1)
        self.freq = col("freq_hz")
        self.ramp = col("ramp_s")
        self.kp = col("kp")
        self.kd = col("kd")
        self.gear = gear
        leg_phase = torch.tensor([_LEG_PHASE[leg] for leg in legs], dtype=torch.float64)
        is_thigh = torch.tensor([part == "thigh" for part in parts])
        is_calf = torch.tensor([part == "calf" for part in parts])
        side = torch.tensor([1.0 if leg.endswith("L") else -1.0 for leg in legs], dtype=torch.float64)
        # Per world and joint: amplitude and phase offset (abduction joints stay at home).
        thigh_amp = col("thigh_amp") * (1.0 + col("left_right_asym") * side)
        self.amp = torch.where(is_thigh, thigh_amp, torch.where(is_calf, col("calf_amp"), 0.0))
        self.offset = leg_phase + torch.where(is_calf, col("calf_lead"), 0.0)

    def targets(self, t: float) -> torch.Tensor:
        """Joint targets [N, J] at time ``t`` (s)."""
        ramp = torch.clamp(t / self.ramp, max=1.0)
        return self.home + ramp * self.amp * torch.sin(2 * math.pi * self.freq * t + self.offset)

    def actions(self, t: float, q: torch.Tensor, qd: torch.Tensor) -> torch.Tensor:
        """PD torques clipped to the motors, as ctrl = torque / gear in [-1, 1]."""
        tau = self.kp * (self.targets(t) - q) - self.kd * qd
        return torch.clamp(tau / self.gear, -1.0, 1.0)


def trunk_rpy(qpos: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw [T, 3] of the free joint's quaternion, by the same helper
    (and convention) the tasks use, so demo and policy angles compare."""
    return quat_to_rpy(torch.from_numpy(qpos[:, 3:7])).numpy()


def simulate(robot, params: list[TrotParams], record_cycles: float = 1.0, cfg: SimCfg | None = None) -> dict:
    """Run one world per parameter set: settle, then record ``record_cycles``
    gait cycles at 100 Hz. Returns numpy arrays [N, T, ...] and fall flags.

    All worlds share the longest cycle's sample count, so a batch should use
    one frequency (the search does). ``cfg``: other physics settings than
    ``EXPERT_SIM`` (its decimation must stay 1)."""
    cfg = cfg or EXPERT_SIM
    if cfg.decimation != 1:
        raise LapWarpError("the expert's PD law runs at every physics step: sim decimation must be 1")
    sub = round(1.0 / (RECORD_RATE_HZ * cfg.timestep))  # physics steps per 100 Hz sample
    n = len(params)
    sim = Sim(robot.MODEL_XML, n, "cpu", cfg)
    q_ids, d_ids = sim.joint_qpos_ids(robot.JOINT_NAMES), sim.joint_dof_ids(robot.JOINT_NAMES)
    act_ids = _actuator_ids(sim, robot.JOINT_NAMES)
    ctl = TrotController(robot.JOINT_NAMES, robot.STANDING_JOINT_POS, params, robot.MOTOR_GEAR)
    sim.reset(torch.ones(n, dtype=torch.bool), sim.default_qpos.expand(n, -1), sim.default_qvel.expand(n, -1))

    # Settle for whole cycles, so recording starts at gait phase 0.
    settle_s = max(round(p.settle_s * p.freq_hz) / p.freq_hz for p in params)
    settle_steps = round(settle_s / cfg.timestep)
    samples = max(round(record_cycles * RECORD_RATE_HZ / p.freq_hz) for p in params)
    out = {k: [] for k in ("qpos", "qvel", "actions")}
    fell = torch.zeros(n, dtype=torch.bool)
    min_height = torch.full((n,), np.inf, dtype=torch.float64)
    step_action_sum = torch.zeros(n, len(act_ids), dtype=torch.float64)
    for step in range(settle_steps + samples * sub):
        t = step * cfg.timestep
        recording = step >= settle_steps
        if recording and (step - settle_steps) % sub == 0:
            out["qpos"].append(sim.qpos.double().clone())
            out["qvel"].append(sim.qvel.double().clone())
            step_action_sum.zero_()
        q = sim.qpos[:, q_ids].double()
        qd = sim.qvel[:, d_ids].double()
        a = ctl.actions(t, q, qd)
        sim.ctrl[:, act_ids] = a.float()
        if recording:
            step_action_sum += a
            if (step - settle_steps) % sub == sub - 1:
                out["actions"].append(step_action_sum / sub)
        sim.step()
        height = sim.qpos[:, 2].double()
        min_height = torch.minimum(min_height, height)
        fell |= height < robot.MIN_TRUNK_HEIGHT
    res = {k: torch.stack(v, dim=1).numpy() for k, v in out.items()}
    res["fell"] = fell.numpy()
    res["min_height"] = min_height.numpy()
    res["q_ids"], res["d_ids"] = q_ids, d_ids
    res["record_start_s"] = settle_steps * cfg.timestep
    return res


def sim_settings(cfg: SimCfg) -> dict:
    """The physics a demo is recorded with, for its metadata: the solver's settings and the versions."""
    from importlib.metadata import version

    return {"engine": "MuJoCo Warp", "device": "cpu", "mujoco_warp": version("mujoco-warp"), "warp": wp.__version__,
            "pd_rate_hz": 1.0 / cfg.timestep,
            **{k: getattr(cfg, k) for k in ("timestep", "cone", "impratio", "iterations", "ls_iterations", "tolerance")}}


def _actuator_ids(sim: Sim, joint_names) -> list[int]:
    """Index of the actuator driving each joint, matched by joint (not by order)."""
    import mujoco

    by_joint = {int(sim.mjm.actuator_trnid[i, 0]): i for i in range(sim.mjm.nu)}
    ids = []
    for name in joint_names:
        j = mujoco.mj_name2id(sim.mjm, mujoco.mjtObj.mjOBJ_JOINT, name)
        if j not in by_joint:
            raise LapWarpError(f"joint '{name}' has no actuator in the model")
        ids.append(by_joint[j])
    return ids


def gait_stats(res: dict, world: int, freq_hz: float) -> dict:
    """Speed and straightness of one world over its recorded window (whole cycles)."""
    qpos = res["qpos"][world]
    cycle = round(RECORD_RATE_HZ / freq_hz)
    if qpos.shape[0] < 2 * cycle:
        raise LapWarpError("gait statistics need at least 2 recorded cycles")
    rpy = trunk_rpy(qpos)
    yaw = np.unwrap(rpy[:, 2])
    # Mean velocity over the window from the mean of the world-frame base velocity
    # (displacement over whole cycles, independent of where the cycle starts).
    v = res["qvel"][world][:, :3].mean(axis=0)
    heading = yaw.mean()
    forward = v[0] * math.cos(heading) + v[1] * math.sin(heading)
    lateral = -v[0] * math.sin(heading) + v[1] * math.cos(heading)
    acts = res["actions"][world]
    return {
        "forward_speed_mps": float(forward),
        "lateral_speed_mps": float(lateral),
        "world_vx_mps": float(v[0]),
        "world_vy_mps": float(v[1]),
        # Between samples of the same gait phase, whole cycles apart: the yaw
        # wobble within a cycle cancels.
        "yaw_rate_rad_s": float((yaw[-cycle] - yaw[0]) / ((len(yaw) - cycle) / RECORD_RATE_HZ)),
        "mean_height_m": float(qpos[:, 2].mean()),
        "min_height_m": float(res["min_height"][world]),
        "max_abs_roll": float(np.abs(rpy[:, 0]).max()),
        "max_abs_pitch": float(np.abs(rpy[:, 1]).max()),
        "action_min": float(acts.min()),
        "action_max": float(acts.max()),
        "fell": bool(res["fell"][world]),
    }


def _score(s: dict, robot) -> float:
    """Lower is better: speed error plus drift; gaits that fall or tilt past the
    task's limits are never chosen."""
    if s["fell"] or s["max_abs_roll"] > 0.75 * robot.MAX_ROLL or s["max_abs_pitch"] > 0.75 * robot.MAX_PITCH:
        return math.inf
    return abs(s["forward_speed_mps"] - TARGET_SPEED) + 2 * abs(s["lateral_speed_mps"]) + abs(s["yaw_rate_rad_s"])


def search(robot, base: TrotParams) -> tuple[TrotParams, list[dict]]:
    """Grid over thigh / calf amplitude and left-right asymmetry, a few cycles
    measured per candidate, all candidates in one batched simulation."""
    grid = list(itertools.product((0.25, 0.3, 0.35), (0.15, 0.2), (-0.02, -0.01, 0.0, 0.01, 0.02)))
    cands = [replace(base, thigh_amp=a, calf_amp=c, left_right_asym=s) for a, c, s in grid]
    res = simulate(robot, cands, record_cycles=MEASURE_CYCLES)
    rows = []
    for i, p in enumerate(cands):
        s = gait_stats(res, i, p.freq_hz)
        rows.append({"thigh_amp": p.thigh_amp, "calf_amp": p.calf_amp, "asym": p.left_right_asym, **s,
                     "score": _score(s, robot)})
    best = min(range(len(cands)), key=lambda i: rows[i]["score"])
    if not math.isfinite(rows[best]["score"]):
        raise LapWarpError("no gait of the search grid walks without falling; widen the grid")
    return cands[best], rows


def make_demo(robot, params: TrotParams, command: str) -> tuple[Demonstration, dict]:
    """Simulate ``params`` alone, measure the gait over a few cycles and turn
    the first recorded cycle into a demo."""
    res = simulate(robot, [params], record_cycles=MEASURE_CYCLES)
    stats = gait_stats(res, 0, params.freq_hz)
    cycle = round(RECORD_RATE_HZ / params.freq_hz)
    res = {k: (v[:, :cycle] if k in ("qpos", "qvel", "actions") else v) for k, v in res.items()}
    acts = res["actions"][0]
    stats |= {"action_min": float(acts.min()), "action_max": float(acts.max()),
              "action_mean_abs": float(np.abs(acts).mean())}
    if stats["fell"]:
        raise LapWarpError(f"the trot with {params} falls (trunk below {robot.MIN_TRUNK_HEIGHT} m)")
    qpos, qvel = res["qpos"][0], res["qvel"][0]
    demo = Demonstration(
        rate_hz=RECORD_RATE_HZ,
        joint_names=tuple(robot.JOINT_NAMES),
        qpos=qpos,
        qvel=qvel,
        joint_pos=qpos[:, res["q_ids"]],
        joint_vel=qvel[:, res["d_ids"]],
        trunk_height=qpos[:, 2],
        trunk_rpy=trunk_rpy(qpos),
        base_lin_vel=qvel[:, :3],  # a free joint's linear velocity is in the world frame
        actions=np.clip(res["actions"][0], -1.0, 1.0),
        metadata={
            "robot": "a1",
            "kind": "open-loop PD trot, one gait cycle",
            "speed_mps": stats["forward_speed_mps"],
            "command": command,
            "params_from": "the defaults of TrotParams were chosen by the same command with --search",
            "params": asdict(params),
            "measured": stats,
            "sim": sim_settings(EXPERT_SIM),
            "sampling": "sample k: state at the start of 10 ms interval k, action = mean of the "
            "500 Hz torque/gear commands applied during that interval",
            "record_start_s": res["record_start_s"],
            "model_sha256": model_checksum(robot.MODEL_XML),
            "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        },
    )
    return demo, stats


def record(args, command: str) -> None:
    """Search the gait (with ``--search``) or take the defaults, and write its demo to ``args.out``."""
    wp.config.quiet = True
    init_warp()  # Warp's start-up without the CPU's no-driver line
    start = time.time()
    params = TrotParams()
    with wp.ScopedDevice("cpu"):
        if args.search:
            params, rows = search(a1, params)
            print(f"{'thigh':>6} {'calf':>5} {'asym':>6} {'v_fwd':>7} {'v_lat':>7} {'yaw/s':>7} {'h':>6} score")
            for r in rows:
                print(f"{r['thigh_amp']:6.2f} {r['calf_amp']:5.2f} {r['asym']:6.2f} {r['forward_speed_mps']:7.3f} "
                      f"{r['lateral_speed_mps']:7.3f} {r['yaw_rate_rad_s']:7.3f} {r['mean_height_m']:6.3f} "
                      f"{r['score']:.3f}")
            print(f"chosen: {params}")
        demo, stats = make_demo(a1, params, command)
    save_demo(args.out, demo)
    print(f"wrote {args.out}: {demo.num_steps} samples at {demo.rate_hz:.0f} Hz ({time.time() - start:.0f} s)")
    print(f"  forward speed {stats['forward_speed_mps']:.3f} m/s, lateral {stats['lateral_speed_mps']:+.3f} m/s, "
          f"yaw rate {stats['yaw_rate_rad_s']:+.3f} rad/s")
    print(f"  trunk height mean {stats['mean_height_m']:.3f} m (min {stats['min_height_m']:.3f}), "
          f"|roll| <= {stats['max_abs_roll']:.3f}, |pitch| <= {stats['max_abs_pitch']:.3f}")
    print(f"  actions in [{stats['action_min']:.3f}, {stats['action_max']:.3f}]")


def main(argv=None) -> None:
    expert_main(argv, "robots.a1.expert", __doc__, record, lambda parser: parser.add_argument(
        "--search", action="store_true", help="tune amplitudes / asymmetry by a small grid first"))


if __name__ == "__main__":
    run_main(main)
