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

from itertools import chain

import torch
from rsl_rl.algorithms import PPO
from torch import nn


class SyncFreePPO(PPO):
    """``rsl_rl.algorithms.PPO`` whose ``update`` reads the device once, at its end."""

    def __init__(self, *args, optimizer: str = "adam", **kwargs):
        super().__init__(*args, optimizer=optimizer, **kwargs)
        self.device_update = (
            optimizer.lower() == "adam"
            and not (self.is_multi_gpu or self.rnd or self.symmetry)
            and not (self.actor.is_recurrent or self.critic.is_recurrent)
        )
        if self.device_update:
            # A tensor learning rate, so the adaptive schedule runs on the device; fused
            # Adam reads it there (the for-each and loop versions need a float).
            params = chain(self.actor.parameters(), self.critic.parameters())
            self.optimizer = torch.optim.Adam(params, lr=float(self.learning_rate), fused=True)
            self._own_learning_rate()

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
        adaptive = self.desired_kl is not None and self.schedule == "adaptive"
        sums = torch.zeros(3, device=self.device)  # value loss, surrogate loss, entropy
        for batch in self.storage.mini_batch_generator(self.num_mini_batches, self.num_learning_epochs):
            if self.normalize_advantage_per_mini_batch:
                with torch.no_grad():
                    batch.advantages = (batch.advantages - batch.advantages.mean()) / (batch.advantages.std() + 1e-8)
            with torch.amp.autocast(
                device_type=torch.device(self.device).type, enabled=self.use_mixed_precision, dtype=torch.bfloat16
            ):
                self.actor(batch.observations, stochastic_output=True)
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

        obs = self.storage.observations.flatten(0, 1)
        self.actor.update_normalization(obs)
        self.critic.update_normalization(obs)
        self.storage.clear()

        # The one read of the update: the mean losses and the learning rate, for the log.
        num_updates = self.num_learning_epochs * self.num_mini_batches
        value, surrogate, entropy, lr = torch.cat((sums / num_updates, self.lr_tensor.view(1))).tolist()
        self.learning_rate = lr
        return {"value": value, "surrogate": surrogate, "entropy": entropy}
