"""rsl-rl's log writers as train.py's ``--logger`` picks them, each given the
resolved config and the training videos.

rsl-rl builds the writer from ``cfg["logger"]`` (a class and its arguments)
once training starts, hands it the config (``store_config``), and at every
iteration's log offers it each ``*.mp4`` under the run folder
(``save_video``); a video made in the background is thus logged at the first
iteration after it is written. TensorBoard shows a video as an animated GIF
in its images tab: the renderer writes ``<name>.gif`` beside the mp4
(``lap_warp.output.training_video``), so that the training loop only reads
a file here.
"""

from __future__ import annotations

import os
import pathlib

import yaml
from rsl_rl.utils.log_writer import LogWriter
from rsl_rl.utils.wandb_log_writer import WandbLogWriter
from torch.utils.tensorboard import SummaryWriter

WANDB_PROJECT = "lap-warp"  # unless WANDB_PROJECT says otherwise


def logger_cfg(name: str) -> dict:
    """rsl-rl's ``logger`` entry for ``--logger name`` (tensorboard or wandb)."""
    if name == "wandb":
        return {"class_name": "lap_warp.learn.loggers:WandbWriter",
                "project_name": os.environ.get("WANDB_PROJECT") or WANDB_PROJECT}
    return {"class_name": "lap_warp.learn.loggers:TensorBoardWriter"}


VIDEO_DIR = "videos"  # <run>/videos/iter_<it>.mp4: the films logged


def _loggable(video: pathlib.Path) -> bool:
    # rsl-rl offers every mp4 under the run folder: W&B's own copies of the films too (which would be
    # logged again at each iteration), and a film being written (a hidden temporary, lap_warp.files.atomic_path).
    return video.parent.name == VIDEO_DIR and video.name.startswith("iter_")


def film_iteration(video: pathlib.Path) -> int:
    """The iteration a film ``iter_<it>.mp4`` was made after."""
    return int(video.stem.split("_")[1])


class TensorBoardWriter(SummaryWriter, LogWriter):
    """rsl-rl's TensorBoard writer, with the config as text and the videos as GIFs."""

    def __init__(self, log_dir: str):
        super().__init__(log_dir=log_dir, flush_secs=10)
        self.logged_videos: set[str] = set()

    def store_config(self, env_cfg, train_cfg: dict) -> None:
        for tag, cfg in (("config/task", env_cfg), ("config/runner", train_cfg)):
            self.add_text(tag, "```\n" + yaml.safe_dump(cfg, sort_keys=False) + "```", 0)

    def save_video(self, video: pathlib.Path, it: int) -> None:
        gif = video.with_suffix(".gif")
        if not _loggable(video) or video.name in self.logged_videos or not gif.is_file():
            return
        from PIL import Image
        from tensorboard.compat.proto.summary_pb2 import Summary

        with Image.open(gif) as image:
            width, height = image.size
        encoded = Summary.Image(height=height, width=width, colorspace=3, encoded_image_string=gif.read_bytes())
        # At the film's own iteration: a film rendered late still sits where it was filmed.
        self._get_file_writer().add_summary(Summary(value=[Summary.Value(tag="video", image=encoded)]),
                                            film_iteration(video))
        self.logged_videos.add(video.name)


class WandbWriter(WandbLogWriter):
    """rsl-rl's W&B writer, with its run inside the run folder (unless WANDB_DIR says
    otherwise), the resolved config as the run's config, and no half-written video."""

    def __init__(self, log_dir: str, project_name: str):
        given = os.environ.get("WANDB_DIR")
        os.environ["WANDB_DIR"] = given or log_dir  # read by wandb.init, which rsl-rl calls without a folder
        try:
            super().__init__(log_dir, project_name)
        finally:
            if given is None:
                del os.environ["WANDB_DIR"]

    def store_config(self, env_cfg, train_cfg: dict) -> None:
        import wandb

        wandb.config.update({"task": env_cfg, "runner": train_cfg}, allow_val_change=True)

    def save_video(self, video: pathlib.Path, it: int) -> None:
        """Each film under a key of its own (``video/iter_<it>``): W&B's steps only rise, so films
        that finish rendering together share a step, where one key would keep only the last."""
        import wandb

        if _loggable(video) and video.name not in self.logged_videos:
            wandb.log({f"video/{video.stem}": wandb.Video(str(video), format="mp4")}, step=it)
            self.logged_videos.add(video.name)
