"""Fit the latent action prior on a demonstration and write its decoder.

    python -m lap_warp.prior --demo robots/a1/trot_demo.npz --latent-dim 6 \\
        --out robots/a1/prior_decoder.pt --overwrite

writes the decoder (torch file), a JSON report and a PNG plot beside it.
"""

from __future__ import annotations

import argparse
import datetime
import json
import shlex
import sys
import time
from pathlib import Path

import numpy as np

from lap_warp.cli_args import check_at_least
from lap_warp.errors import LapWarpError
from lap_warp.files import check_output_file
from lap_warp.prior.autoencoder import PCA_TARGET, fit_prior, pca_report, save_prior
from lap_warp.prior.demos import file_checksum, load_demo


def _plot(path: Path, pca: dict, losses: list[float], latent_dim: int) -> None:
    """PCA explained variance and the loss curve, one small PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(8, 3), dpi=80)
    k = np.arange(1, len(pca["explained_variance_ratio"]) + 1)
    ax1.bar(k, pca["explained_variance_ratio"], color="tab:blue", label="per component")
    ax1.plot(k, pca["cumulative"], "o-", color="tab:orange", label="cumulative")
    ax1.axhline(pca["target"], color="grey", ls="--", lw=1)
    ax1.axvline(latent_dim, color="tab:green", ls=":", lw=1, label=f"latent dim {latent_dim}")
    ax1.set(xlabel="principal component", ylabel="explained variance", title="PCA of expert actions")
    ax1.legend(fontsize=7)
    ax2.semilogy(np.arange(1, len(losses) + 1), losses)
    ax2.set(xlabel="epoch", ylabel="loss", title="autoencoder training")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _field(demo, field: str, offset, scale) -> tuple[np.ndarray, dict | None]:
    """The demo's data the prior encodes, and how positions were normalised."""
    if field == "actions":
        if offset or scale:
            raise LapWarpError("--offset and --scale are for --field joint_pos")
        return demo.actions, None
    if not offset or not scale:
        raise LapWarpError("--field joint_pos needs --offset (the standing pose) and --scale (the position scale)")
    n = demo.num_joints
    off, sc = (np.broadcast_to(np.asarray(v, dtype=float), (n,)).copy() if len(v) in (1, n) else None
               for v in (offset, scale))
    if off is None or sc is None or (sc <= 0).any():
        raise LapWarpError(f"--offset and --scale take one value or {n} (scales > 0)")
    u = (demo.joint_pos - off) / sc
    if np.abs(u).max() > 1.0:
        raise LapWarpError(f"the demo's joint positions reach {np.abs(u).max():.2f} x --scale from --offset: "
                           "a policy's targets within [-1, 1] x scale could not reproduce them; widen --scale")
    return u, {"offset": off.tolist(), "scale": sc.tolist()}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="Fit the latent action prior on a demonstration's actions.")
    parser.add_argument("--demo", required=True, help="demonstration .npz (an expert's, e.g. python -m robots.a1.expert)")
    parser.add_argument("--latent-dim", type=int, default=6)
    parser.add_argument("--out", required=True, help="output decoder .pt (a .json report and .png plot go beside it)")
    parser.add_argument("--epochs", type=int, default=10_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--log-every", type=int, default=1000)
    parser.add_argument("--field", choices=("actions", "joint_pos"), default="actions",
                        help="what the prior encodes: the expert's torque commands, or its joint positions "
                             "(for position control), normalised as (q - offset) / scale")
    parser.add_argument("--offset", type=float, nargs="+", help="joint_pos: per joint (or one), the standing pose")
    parser.add_argument("--scale", type=float, nargs="+", help="joint_pos: per joint (or one), the position scale")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing --out (and its .json, .png)")
    args = parser.parse_args(argv)
    command = f"python -m lap_warp.prior {shlex.join(sys.argv[1:] if argv is None else argv)}"
    try:
        check_at_least(epochs=(args.epochs, 1))
        if Path(args.out).suffix != ".pt":  # its report and plot go beside it as .json and .png
            raise LapWarpError(f"--out must be a .pt file, got {args.out}")
        for path in (Path(args.out), Path(args.out).with_suffix(".json"), Path(args.out).with_suffix(".png")):
            check_output_file(path, "--out", args.overwrite)  # before the fit, whose result it is to hold
        demo = load_demo(args.demo)
        if not 1 <= args.latent_dim <= demo.num_joints:
            raise LapWarpError(f"--latent-dim must be in [1, {demo.num_joints}], got {args.latent_dim}")
        data, normalisation = _field(demo, args.field, args.offset, args.scale)
        pca = pca_report(data)
        print(f"PCA of {demo.num_steps} {args.field} x {demo.num_joints} joints:")
        print(" comp  ratio   cumulative")
        for i, (r, c) in enumerate(zip(pca["explained_variance_ratio"], pca["cumulative"]), 1):
            print(f" {i:4d}  {r:.4f}  {c:.4f}")
        print(f"{pca['components_for_target']} components explain >= {100 * PCA_TARGET:.0f} % of the variance")
        start = time.time()
        model, hist = fit_prior(data, args.latent_dim, args.epochs, seed=args.seed, log_every=args.log_every)
        seconds = time.time() - start
        out = Path(args.out)
        meta = {
            "field": args.field,
            **({"normalisation": normalisation} if normalisation else {}),
            "joint_names": list(demo.joint_names),
            "demo_path": str(args.demo),
            "demo_sha256": file_checksum(args.demo),
            "demo_robot": demo.metadata.get("robot"),
            "model_sha256": demo.metadata.get("model_sha256"),
            "final_loss": hist["loss"],
            "final_mse": hist["mse"],
            "max_abs_latent": hist["max_abs_latent"],
            "pca": pca,
            "train": {"epochs": args.epochs, "batch_size": 32, "lr": 3e-4, "weight_decay": 1e-8, "seed": args.seed,
                      "dtype": "float64", "seconds": round(seconds, 1)},
            "command": command,
            "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        }
        save_prior(out, model, meta)
        report = meta | {"action_dim": model.action_dim, "latent_dim": model.latent_dim}
        out.with_suffix(".json").write_text(json.dumps(report, indent=1) + "\n")
        _plot(out.with_suffix(".png"), pca, hist["epoch_loss"], args.latent_dim)
    except LapWarpError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"final loss {hist['loss']:.3e}, reconstruction MSE {hist['mse']:.3e}, max |z| {hist['max_abs_latent']:.3f} "
          f"({seconds:.0f} s)")
    print(f"wrote {out}, {out.with_suffix('.json')}, {out.with_suffix('.png')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
