"""Run an exported policy in classic MuJoCo from its files alone: policy.onnx and scene.xml.

    python deploy_mujoco EXPORT_DIR --steps 1000 --command 0.3 0 --out run/
    python deploy_mujoco EXPORT_DIR --command_schedule commands.txt --latency 1
    python deploy_mujoco EXPORT_DIR --start EXPORT_DIR/rollout_mujoco.npz --steps 50

This folder imports only numpy, mujoco and onnxruntime (and Python's own
modules): copy it beside an export of ``play.py`` and run it there (``python -m
lap_warp.tools.deploy_mujoco`` in a lap-warp checkout). Its modules: ``state``
(one world's float32 state, bodies, rotations), ``terms`` (the observation
terms), ``reader`` (the export and the command), ``runner`` (the control loop),
``report`` (the files written), ``cli``. What it knows of the task comes from
the ONNX file's metadata (``metadata_props``, JSON values, written by lap-warp's
export):

  1. scene.xml is loaded and checked against the metadata's ``model_sha256``;
  2. every world starts at the model's default state with the actuated joints at
     ``default_joint_pos`` (or at step 0 of a rollout of the same scene, ``--start``:
     its qpos, qvel, phase and target of each world);
  3. each control step: the "policy" observation is built term by term from MuJoCo's
     state and sensors as ``observation_terms`` says (slices, scales, clips; a height
     scan by ``mj_ray`` on the scene's terrain, as the term's ``layout`` says), the
     network maps it to the command (and the raw action, which ``last_action`` reads
     at the next step: zero at the first), which goes to ``ctrl`` ``latency`` steps
     later (a world holds its first command until then, as the trainer's
     ``action_latency``), then ``physics_dt`` sub-steps up to ``control_dt``.
A term it does not know is refused in one line. The velocity command
(``command_names``) is ``--command VX VY [YAW]``, a schedule file (lines
``time_s vx vy [yaw]``, times from 0, ``#`` comments), or the fixed command the
task was trained with. There are no rewards, terminations or resets: one
episode per world. Written into ``--out`` (default EXPORT_DIR/deploy):
``rollout.npz`` and ``summary.json`` in play.py's form (the state, observation,
command (what went to ``ctrl``), raw action, torque, speed and foot force of every
step and world; a body-frame command's ``command_vel_w`` is it turned by the base's
yaw, as the trainer records it). Where the policy takes a velocity command, the summary's ``velocity`` adds, over the steps from
``--skip_s`` (1 s) on: the RMS error of each commanded component against the
base's velocity after the step, in the frame its name says (``*_w`` world,
``*_b`` body, ``wz`` the yaw rate), the mean mechanical power sum_j |tau_j qdot_j|
(W) and the cost of transport E / (m g d) over the steps with a moving command.
With no terminations here, it has no fall figures.

The solver is MuJoCo's converged default (100 iterations, 50 line-search ones)
unless ``--iterations`` / ``--ls_iterations`` say otherwise, as for
``play.py --engine mujoco``.
"""

from __future__ import annotations

from .report import velocity_report, write_outputs
from .runner import Deployment
from .state import DeployError

__all__ = ["Deployment", "DeployError", "velocity_report", "write_outputs"]
