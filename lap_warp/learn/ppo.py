"""rsl-rl's PPO with an update that never waits on the device between minibatches.

rsl-rl reads four values back to the host in every minibatch: the KL
divergence, compared in Python to adapt the learning rate, and the three
losses it averages for the log. On a GPU each read stops the host until the
device has finished, so the launches of the next minibatch cannot overlap
the work of this one. At thousands of worlds the update is launch-bound,
and costs about the same at 512 worlds as at 4096 (docs/benchmarks.md).

Here the learning rate is a device tensor, adapted on the device and read
by a fused Adam; the losses are summed on the device and read once per
update. The algorithm is rsl-rl's: tests/test_ppo.py checks one update of
each against the other from the same state. Configurations this update
does not cover (recurrent models, RND, symmetry, several GPUs, optimisers
other than Adam) run rsl-rl's own update.
"""

from __future__ import annotations

import types
from contextlib import contextmanager
from itertools import chain

import torch
from rsl_rl.algorithms import PPO
from rsl_rl.modules import GaussianDistribution
from rsl_rl.storage import RolloutStorage
from tensordict import TensorDict
from torch import nn

from lap_warp.errors import LapWarpError


class SyncFreePPO(PPO):
    """``rsl_rl.algorithms.PPO`` whose ``update`` reads the device once, at its end."""

    def __init__(self, *args, optimizer: str = "adam", adam_eps: float = 1e-8, **kwargs):
        """``adam_eps``: the fused Adam's epsilon (rsl-rl's own update keeps torch's 1e-8)."""
        super().__init__(*args, optimizer=optimizer, **kwargs)
        self.device_update = (
            optimizer.lower() == "adam"
            and not (self.is_multi_gpu or self.rnd or self.symmetry)
            and not (self.actor.is_recurrent or self.critic.is_recurrent)
        )
        if self.device_update:
            # A tensor learning rate, so the adaptive schedule runs on the device; fused
            # Adam reads it there (the for-each and loop versions need a float). A step
            # captured in a CUDA graph also needs Adam's step count on the device.
            params = chain(self.actor.parameters(), self.critic.parameters())
            self.optimizer = torch.optim.Adam(params, lr=float(self.learning_rate), eps=adam_eps, fused=True,
                                              capturable=self._captures_step())
            self._own_learning_rate()
        elif optimizer.lower() == "adam":  # rsl-rl's own update (several GPUs, RND...), with this epsilon too
            for group in self.optimizer.param_groups:
                group["eps"] = adam_eps

    def _captures_step(self) -> bool:
        """Whether the minibatch step is replayed as a CUDA graph (``GraphedPPO``)."""
        return False

    def _update_distribution(self, obs: TensorDict) -> None:
        """The actor's forward pass into its distribution, without rsl-rl's sample:
        ``torch.normal`` checks on the host that its scale is not negative (a
        device read, and not allowed in a CUDA graph)."""
        self.actor.distribution.update(self.actor.mlp(self.actor.get_latent(obs)))

    def act(self, obs: TensorDict) -> torch.Tensor:
        """rsl-rl's ``act`` with the Gaussian sample drawn as mean + std * N(0, 1),
        not by ``torch.normal``, whose host check would read the device at every
        collection step and stop the host from queueing the next step while the
        GPU runs this one. The actions have the same distribution; the rest of
        the transition is rsl-rl's."""
        if not (self.device_update and isinstance(self.actor.distribution, GaussianDistribution)):
            return super().act(obs)
        t = self.transition
        t.hidden_states = (self.actor.get_hidden_state(), self.critic.get_hidden_state())
        self._update_distribution(obs)
        distribution = self.actor.distribution
        t.actions = (distribution.mean + distribution.std * torch.randn_like(distribution.mean)).detach()
        t.values = self.critic(obs).detach()
        t.actions_log_prob = self.actor.get_output_log_prob(t.actions).detach()
        t.distribution_params = tuple(p.detach() for p in self.actor.output_distribution_params)
        t.observations = obs
        return t.actions

    def _own_learning_rate(self) -> None:
        """One device tensor as every parameter group's learning rate (again
        after loading a checkpoint, whose rate may be a float or another tensor)."""
        self.lr_tensor = torch.tensor(float(self.optimizer.param_groups[0]["lr"]), device=self.device)
        for group in self.optimizer.param_groups:
            group["lr"] = self.lr_tensor
        self.learning_rate = float(self.lr_tensor)

    def load(self, loaded_dict: dict, load_cfg: dict | None, strict: bool) -> bool:
        result = super().load(loaded_dict, load_cfg, strict)
        if self.device_update:
            self._own_learning_rate()
        return result

    def _adapt_learning_rate(self, kl_mean: torch.Tensor) -> None:
        """rsl-rl's adaptive schedule, as device arithmetic: / 1.5 above twice
        the desired KL (not below 1e-5), x 1.5 under half of it (not above 1e-2)."""
        lr = self.lr_tensor
        lower = torch.clamp(lr / 1.5, min=1e-5)
        higher = torch.clamp(lr * 1.5, max=1e-2)
        grow = (kl_mean < self.desired_kl / 2.0) & (kl_mean > 0.0)
        lr.copy_(torch.where(kl_mean > self.desired_kl * 2.0, lower, torch.where(grow, higher, lr)))

    def update(self) -> dict[str, float]:
        if not self.device_update:
            return super().update()
        sums = torch.zeros(3, device=self.device)  # value loss, surrogate loss, entropy
        for batch in self.storage.mini_batch_generator(self.num_mini_batches, self.num_learning_epochs):
            self._minibatch_step(batch, sums)
        return self._finish_update(sums)

    def _minibatch_step(self, batch, sums: torch.Tensor) -> None:
        """rsl-rl's PPO step on one minibatch, every value left on the device (losses added to ``sums``)."""
        adaptive = self.desired_kl is not None and self.schedule == "adaptive"
        if self.normalize_advantage_per_mini_batch:
            with torch.no_grad():
                batch.advantages = (batch.advantages - batch.advantages.mean()) / (batch.advantages.std() + 1e-8)
        with torch.amp.autocast(
            device_type=torch.device(self.device).type, enabled=self.use_mixed_precision, dtype=torch.bfloat16
        ):
            self._update_distribution(batch.observations)  # rsl-rl also draws a sample here, unused
            log_prob = self.actor.get_output_log_prob(batch.actions)
            values = self.critic(batch.observations)
            entropy = self.actor.output_entropy
            if adaptive:
                with torch.no_grad():
                    kl = self.actor.get_kl_divergence(batch.old_distribution_params, self.actor.output_distribution_params)
                    self._adapt_learning_rate(kl.mean())

            advantages = torch.squeeze(batch.advantages)
            ratio = torch.exp(log_prob - torch.squeeze(batch.old_actions_log_prob))
            clipped = torch.clamp(ratio, 1.0 - self.clip_param, 1.0 + self.clip_param)
            surrogate_loss = torch.max(-advantages * ratio, -advantages * clipped).mean()
            if self.use_clipped_value_loss:
                value_clipped = batch.values + (values - batch.values).clamp(-self.clip_param, self.clip_param)
                value_loss = torch.max((values - batch.returns).pow(2), (value_clipped - batch.returns).pow(2)).mean()
            else:
                value_loss = (batch.returns - values).pow(2).mean()
            entropy_mean = entropy.mean()
            loss = surrogate_loss + self.value_loss_coef * value_loss - self.entropy_coef * entropy_mean

        self.optimizer.zero_grad()
        loss.backward()
        nn.utils.clip_grad_norm_(self.actor.parameters(), self.max_grad_norm)
        nn.utils.clip_grad_norm_(self.critic.parameters(), self.max_grad_norm)
        self.optimizer.step()
        sums += torch.stack((value_loss, surrogate_loss, entropy_mean)).detach().float()

    def _finish_update(self, sums: torch.Tensor) -> dict[str, float]:
        obs = self.storage.observations.flatten(0, 1)
        self.actor.update_normalization(obs)
        self.critic.update_normalization(obs)
        self.storage.clear()

        # The one read of the update: the mean losses and the learning rate, for the log.
        num_updates = self.num_learning_epochs * self.num_mini_batches
        value, surrogate, entropy, lr = torch.cat((sums / num_updates, self.lr_tensor.view(1))).tolist()
        self.learning_rate = lr
        return {"value": value, "surrogate": surrogate, "entropy": entropy}


class GraphedPPO(SyncFreePPO):
    """``SyncFreePPO`` whose minibatch step and collection-step ``act`` are CUDA graphs, replayed.

    Without host reads the update is still bound by the host: a minibatch
    step is about 200 kernel launches of a few microseconds of GPU work each,
    and Python takes longer to issue them than the GPU to run them (at 4096
    worlds on an H100, 29 ms of GPU work in a 160 ms update,
    docs/benchmarks.md). Captured once, the step is one launch.

    The graph reads fixed buffers, so each update first copies the rollout
    into flat buffers of its own (rsl-rl replaces some storage tensors, such
    as the advantages, every update), and a minibatch is chosen by copying
    its indices into a fixed index buffer. The first update runs eagerly
    (the warm-up a capture needs: the optimiser's state and the autograd
    buffers exist after it); the second captures the step. Loading a
    checkpoint replaces the optimiser's state, so the step is captured
    again after it. On the CPU or with mixed precision the step runs
    eagerly: the same arithmetic. A capture that fails is an error that
    names the setting to turn off.

    The collection step's ``act`` (the two networks' forward passes, the
    sample and its log-probability: many small launches, bound by the host
    as the update was) is captured the same way, on its second call: each step
    copies the observations into the graph's input and replays it.
    """

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.graphs = self._captures_step()
        self._flat: dict | None = None
        self._graph: torch.cuda.CUDAGraph | None = None
        self._warmed_up = False  # an eager update has run since the optimiser's state was made
        self._act_graph: types.SimpleNamespace | None = None  # the graph, its input and output tensors
        self._act_warmed_up = False

    def _captures_step(self) -> bool:
        return self.device_update and torch.device(self.device).type == "cuda" and not self.use_mixed_precision

    def load(self, loaded_dict: dict, load_cfg: dict | None, strict: bool) -> bool:
        result = super().load(loaded_dict, load_cfg, strict)
        self._graph, self._warmed_up = None, False  # new optimiser state and learning-rate tensor
        self._act_graph, self._act_warmed_up = None, False
        return result

    @property
    def graph_captured(self) -> bool:
        return self._graph is not None

    def update(self) -> dict[str, float]:
        if not self.device_update:
            return super().update()
        flat = self._load_rollout()
        # rsl-rl's minibatch order: one permutation, the same in every epoch.
        mini_batch_size = flat["index"].shape[0]
        order = torch.randperm(self.num_mini_batches * mini_batch_size, device=self.device)
        flat["sums"].zero_()
        if self.graphs and self._graph is None and self._warmed_up:
            self._capture()
        for _ in range(self.num_learning_epochs):
            for i in range(self.num_mini_batches):
                flat["index"].copy_(order[i * mini_batch_size:(i + 1) * mini_batch_size])
                if self._graph is not None:
                    self._graph.replay()
                else:
                    self._step_on_index()
        self._warmed_up = True
        with _fixed_buffers(self.actor, self.critic):  # the graph reads the normaliser's buffers where they are
            return self._finish_update(flat["sums"].clone())

    def _load_rollout(self) -> dict:
        """The rollout in this update's fixed flat buffers (made on the first update)."""
        st = self.storage
        source = {
            "observations": st.observations.flatten(0, 1), "actions": st.actions.flatten(0, 1),
            "values": st.values.flatten(0, 1), "returns": st.returns.flatten(0, 1),
            "advantages": st.advantages.flatten(0, 1), "old_actions_log_prob": st.actions_log_prob.flatten(0, 1),
        }
        params = [p.flatten(0, 1) for p in st.distribution_params]
        if self._flat is None:
            batch_size = st.num_envs * st.num_transitions_per_env
            self._flat = {key: value.clone() for key, value in source.items()}
            self._flat["params"] = [p.clone() for p in params]
            self._flat["index"] = torch.zeros(batch_size // self.num_mini_batches, dtype=torch.long, device=self.device)
            self._flat["sums"] = torch.zeros(3, device=self.device)
        else:
            for key, value in source.items():
                self._flat[key].copy_(value)
            for mine, theirs in zip(self._flat["params"], params):
                mine.copy_(theirs)
        return self._flat

    def _step_on_index(self) -> None:
        flat, index = self._flat, self._flat["index"]
        observations = flat["observations"]
        batch = RolloutStorage.Batch(
            # No device given: TensorDict would then move (and synchronise) what is already there.
            observations=TensorDict({k: v[index] for k, v in observations.items()}, batch_size=[index.shape[0]]),
            actions=flat["actions"][index], values=flat["values"][index], advantages=flat["advantages"][index],
            returns=flat["returns"][index], old_actions_log_prob=flat["old_actions_log_prob"][index],
            old_distribution_params=tuple(p[index] for p in flat["params"]),
        )
        self._minibatch_step(batch, flat["sums"])

    def _capture(self) -> None:
        self._graph = _captured("the PPO minibatch step", self._step_on_index)

    @property
    def act_graph_captured(self) -> bool:
        return self._act_graph is not None

    def act(self, obs: TensorDict) -> torch.Tensor:
        if not (self.graphs and isinstance(self.actor.distribution, GaussianDistribution)):
            return super().act(obs)
        if self._act_graph is None:
            if not self._act_warmed_up:
                self._act_warmed_up = True
                return super().act(obs)
            self._capture_act(obs)
        g = self._act_graph
        for key, static in g.obs.items():
            static.copy_(obs[key])
        g.graph.replay()
        t = self.transition
        t.hidden_states = (None, None)  # feed-forward networks only: the update's condition
        # The actions are cloned: the task keeps the step's action, and the next replay overwrites
        # the graph's output. The rest is copied into the storage before the next step.
        t.actions = g.actions.clone()
        t.values, t.actions_log_prob, t.distribution_params = g.values, g.actions_log_prob, g.distribution_params
        t.observations = obs
        return t.actions

    def _capture_act(self, obs: TensorDict) -> None:
        g = types.SimpleNamespace(obs={key: obs[key].clone() for key in obs.keys()})
        static_td = TensorDict(g.obs, batch_size=obs.batch_size)

        def sample() -> None:
            SyncFreePPO.act(self, static_td)
            t = self.transition
            g.actions, g.values, g.actions_log_prob = t.actions, t.values, t.actions_log_prob
            g.distribution_params = t.distribution_params

        g.graph = _captured("the policy's act", sample)
        self.transition.clear()
        self._act_graph = g


def _captured(what: str, step) -> torch.cuda.CUDAGraph:
    """``step`` captured as a CUDA graph, or an error naming the setting that turns graphs off."""
    if torch.cuda.current_stream() == torch.cuda.default_stream():
        # CUDA cannot capture on the legacy stream, and the eager warm-up's autograd nodes
        # belong to it: a capture on any other stream would make the legacy stream wait on the
        # capturing one, and fail. A task puts torch on Warp's stream.
        raise LapWarpError(
            f"{what} cannot be captured with torch on CUDA's legacy default stream: run torch on a stream "
            "of its own (lap_warp.sim.streams.use_warp_stream(device), as every task does)\n"
            "or train without graphs: --set runner.graph_update=false"
        )
    graph = torch.cuda.CUDAGraph()
    try:
        # On torch's current stream, where the eager warm-up ran: capturing on a side stream
        # leaves the parameters' AccumulateGrad nodes on the warm-up's stream, and autograd
        # warns of a stream mismatch.
        with torch.cuda.graph(graph, stream=torch.cuda.current_stream()):
            step()
    except RuntimeError as error:
        # Not carried on eagerly: a failed capture can leave torch's CUDA random generator
        # in capture mode, and the next random draw fails.
        raise LapWarpError(
            f"{what} could not be captured as a CUDA graph: {error}\n"
            "train without it: --set runner.graph_update=false"
        ) from error
    return graph


@contextmanager
def _fixed_buffers(*modules: nn.Module):
    """Buffers that the block replaces (rsl-rl's normaliser assigns a new
    ``_std``) are copied back into the tensors that were there, so that a
    captured graph keeps reading the current values."""
    before = [(m, name, b) for module in modules for m in module.modules() for name, b in m.named_buffers(recurse=False)]
    yield
    for m, name, old in before:
        new = getattr(m, name)
        if new is not old:
            old.copy_(new)
            setattr(m, name, old)
