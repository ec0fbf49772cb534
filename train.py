"""Train a registered task with rsl-rl PPO.

    python train.py --task a1_flat_latent                 # GPU if present
    python train.py --task a1_flat --device cpu --max_iterations 2
    python train.py --task a1_flat --resume latest        # continue the newest run
    python train.py --list
    torchrun --nproc_per_node=4 train.py --task a1_flat_latent --distributed   # 4 GPUs of one host

Runs are written to logs/<task>/<run>/: checkpoints model_<it>.pt and the
resolved config (config.yaml), each written atomically, TensorBoard events, and
finished.json once the run ends as asked (play.py's 'latest' takes such a run);
with --video_every K, films of the policy in videos/ (rendered in the background;
--video_later records the states for python -m lap_warp.tools.render), and with
--logger wandb a Weights & Biases run (WANDB_MODE=offline: no account needed).
Nothing is written before every input is checked (task, overrides,
device, checkpoint and its networks, log folder). Ctrl-C or SIGTERM stops
the run after its iteration, with a checkpoint, and exits non-zero.
"""

from pathlib import Path

from lap_warp.cli_args import run_main
from lap_warp.learn.train_args import parse_args


def main(argv=None) -> Path:
    """Train as ``train.py argv`` does; returns the run folder."""
    args = parse_args(argv, description=__doc__)  # --help and a malformed argument answer before the slow imports
    from lap_warp.cli import run_training  # a bad task name or --list too: the registry imports no task until built

    return run_training(args=args)


if __name__ == "__main__":
    run_main(main)
