"""A task's step queues its work on the device and never waits for it.

On a GPU, anything in a step that moves data between host and device (an
index given as a Python list, a boolean-mask index, a tensor built from host
values, a value read back to Python) makes the host wait until the queued physics has run, and
the rest of the step is then launched into an idle GPU. The CPU suite cannot
see the wait, so it catches the calls that cause it, in one step of each
kind of task: free, planar and hinged bases, torque, latent and PD actions,
the style term and every randomisation term.
"""

from __future__ import annotations

import contextlib
import dataclasses
import traceback

import pytest
import torch

from lap_warp.task_cfg import randomization_events
from lap_warp.tools.throughput import torch_calls_per_step
from tests.conftest import make_task

_READS = ("item", "tolist", "cpu", "numpy", "__bool__", "__float__", "__int__")


def _caller() -> str:
    frames = [f for f in traceback.extract_stack()[:-2] if "/tests/" not in f.filename and "lap_warp" in f.filename
              or "/tasks/" in f.filename or "/robots/" in f.filename]
    f = frames[-1] if frames else traceback.extract_stack()[-3]
    return f"{f.filename.rsplit('/', 2)[-2]}/{f.filename.rsplit('/', 1)[-1]}:{f.lineno} {f.line}"


def _waits(key) -> str | None:
    """What in an index makes the host wait: a Python list (copied to the device) or a
    boolean mask (its size is read back)."""
    for k in key if isinstance(key, tuple) else (key,):
        if isinstance(k, list):
            return "index by a Python list"
        if isinstance(k, torch.Tensor) and k.dtype == torch.bool:
            return "index by a boolean mask"
    return None


@contextlib.contextmanager
def host_round_trips(monkeypatch):
    """Inside the block, record every tensor op that copies between host and device."""
    seen: list[str] = []
    get, put = torch.Tensor.__getitem__, torch.Tensor.__setitem__

    def getitem(self, key):
        if what := _waits(key):
            seen.append(f"{what} at {_caller()}")
        return get(self, key)

    def setitem(self, key, value):
        if what := _waits(key):
            seen.append(f"{what} at {_caller()}")
        return put(self, key, value)

    def read(name):
        original = getattr(torch.Tensor, name)

        def wrapped(self, *args, **kwargs):
            seen.append(f"Tensor.{name} at {_caller()}")
            return original(self, *args, **kwargs)
        return wrapped

    make, as_tensor = torch.tensor, torch.as_tensor

    def tensor(*args, **kwargs):
        seen.append(f"torch.tensor at {_caller()}")
        return make(*args, **kwargs)

    def as_tensor_(data, *args, **kwargs):
        if not isinstance(data, torch.Tensor):
            seen.append(f"torch.as_tensor of host data at {_caller()}")
        return as_tensor(data, *args, **kwargs)

    with monkeypatch.context() as m:
        m.setattr(torch.Tensor, "__getitem__", getitem)
        m.setattr(torch.Tensor, "__setitem__", setitem)
        for name in _READS:
            m.setattr(torch.Tensor, name, read(name))
        m.setattr(torch, "tensor", tensor)
        m.setattr(torch, "as_tensor", as_tensor_)
        yield seen


def test_the_recorder_sees_each_kind_of_round_trip(monkeypatch):
    x = torch.zeros(4, 3)
    with host_round_trips(monkeypatch) as seen:
        x[:, [0, 2]]
        x.sum().item()
        bool(x.any())
        torch.tensor([1, 2])
        x[:, torch.tensor([0, 2]).clone()]  # noqa: B018  (a tensor built in the block: one entry)
        x[x > 0] = 1.0
    assert len(seen) == 6, seen
    with host_round_trips(monkeypatch) as seen:
        idx = torch.arange(2)
        x[:, idx] = torch.where(x[:, idx] > 0, 1.0, x[:, idx])
    assert seen == []


def _randomization(position: bool) -> dict:
    events = {name: dataclasses.asdict(cfg) for name, cfg in randomization_events(position).items()}
    for name in ("friction", "base_mass", "base_com"):
        events[name]["mode"] = "reset"
    events["push"]["interval_s"] = [0.02, 0.05]
    events["ground"] = {"func": "ground_friction", "params": {"scale_range": [0.5, 1.0]}}
    return events


TASKS = {  # one of each kind, with the overrides that reach the rest of its step
    "a1_flat_latent_style": {"events": {"friction": {"func": "foot_friction", "params": {"scale_range": [0.7, 1.3]}},
                                        "push": {"func": "push_base", "mode": "interval", "interval_s": [0.02, 0.05],
                                                 "params": {"velocity": 0.5}}}},  # free base, prior, style, events
    "a1x2_rod_latent_style": {},  # hinged bases under a free rod, one prior twice
    "halfcheetah_latent_style": {},  # planar base
    "ant_latent_style": {},  # a healthy-range termination
    "humanoid": {},  # body kinematics refreshed after the physics
    "h1_expert": {},  # joint targets through the PD term at the physics rate
    # Every randomisation term, the mass and COM drawn at resets (mujoco_warp's set_const in the step):
    "a1_flat": {"events": _randomization(False)},  # torque: motor strength and latency on the command
    "a1_flat_position": {"events": _randomization(True)},  # PD gains in the servos
}


@pytest.mark.parametrize("name", list(TASKS))
def test_a_step_makes_no_host_round_trip(name, monkeypatch):
    # The periodic capacity check reads one small array by design, every k steps: not here.
    task = make_task(name, num_envs=2, env={"capacity_check_interval": 10**9}, **TASKS[name])
    task.reset_all()
    gen = torch.Generator().manual_seed(0)
    actions = [3 * torch.randn(2, task.num_actions, generator=gen) for _ in range(3)]
    task.step(actions[0])
    with host_round_trips(monkeypatch) as seen:
        for a in actions[1:]:
            task.step(a)
    assert seen == [], "\n".join(sorted(set(seen)))


def test_a_velocity_step_stays_within_its_launch_budget():
    # On a GPU the velocity task's step outside the physics is bound by its kernel launches:
    # a derived value made once per reader, or one op per reward term where one for all of them
    # does, multiplies it (docs/benchmarks.md, CPU: the counts before and after they were batched).
    task = make_task("a1_velocity", num_envs=2, env={"capacity_check_interval": 10**9})
    task.reset_all()
    calls = torch_calls_per_step(task)
    assert 100 < calls <= 700, calls  # the counter sees the step's calls, and not too many
