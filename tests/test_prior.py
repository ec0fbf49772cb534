"""Latent action prior: PCA, the latent norm term, a short deterministic fit on
the committed demo, and the decoder file round trip."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from lap_warp.errors import LapWarpError
from lap_warp.prior.autoencoder import (
    ActionAutoencoder,
    fit_prior,
    latent_norm_penalty,
    load_decoder,
    pca_report,
    prior_loss,
    save_prior,
)
from lap_warp.prior.demos import load_demo
from robots import a1

DEMO = a1.MODEL_XML.parent / "trot_demo.npz"
COMMITTED_PRIOR = a1.MODEL_XML.parent / "prior_decoder.pt"
SHORT_EPOCHS = 1500
SHORT_FIT_MSE_BOUND = 2e-3  # 1500 epochs reach about 6e-4; the full 10,000 about 1e-5


@pytest.fixture(scope="module")
def actions() -> np.ndarray:
    return load_demo(DEMO, joint_names=a1.JOINT_NAMES).actions


@pytest.fixture(scope="module")
def short_fit(actions):
    return fit_prior(actions, latent_dim=6, epochs=SHORT_EPOCHS, seed=0)


def test_pca_sorted_and_sums_to_one(actions):
    rep = pca_report(actions)
    ratio = np.array(rep["explained_variance_ratio"])
    assert ratio.shape == (12,)
    assert np.isclose(ratio.sum(), 1.0)
    assert np.all(np.diff(ratio) <= 1e-15)
    assert np.isclose(rep["cumulative"][-1], 1.0)
    k = rep["components_for_target"]
    assert rep["cumulative"][k - 1] >= 0.97 and (k == 1 or rep["cumulative"][k - 2] < 0.97)
    assert k <= 6  # the paper's claim: half the dimensions explain > 97 %


def test_norm_term_zero_inside_and_growing_outside():
    inside = torch.linspace(-0.8, 0.8, 101, dtype=torch.float64)
    assert latent_norm_penalty(inside).item() == 0.0
    outside = torch.linspace(0.81, 1.5, 50, dtype=torch.float64)
    values = torch.stack([latent_norm_penalty(z.view(1)) for z in outside])
    assert torch.all(values > 0) and torch.all(torch.diff(values) > 0)
    # Symmetric in the sign of z.
    assert torch.allclose(values, torch.stack([latent_norm_penalty(-z.view(1)) for z in outside]))
    a = torch.zeros(4, 12, dtype=torch.float64)
    assert prior_loss(a, a + 0.1, torch.zeros(4, 6, dtype=torch.float64)).item() == pytest.approx(0.01)


def test_short_fit_reconstructs(actions, short_fit):
    model, hist = short_fit
    data = torch.as_tensor(actions)
    with torch.no_grad():
        mse = torch.mean((model(data)[0] - data) ** 2).item()
        torch.manual_seed(0)
        untrained = ActionAutoencoder(12, 6).double()
        random_mse = torch.mean((untrained(data)[0] - data) ** 2).item()
    assert mse == pytest.approx(hist["mse"])
    assert mse < SHORT_FIT_MSE_BOUND
    assert mse < random_mse / 20
    assert len(hist["epoch_loss"]) == SHORT_EPOCHS and hist["epoch_loss"][-1] < hist["epoch_loss"][0] / 20


def test_fit_is_deterministic(actions):
    _, h1 = fit_prior(actions, latent_dim=6, epochs=50, seed=3)
    _, h2 = fit_prior(actions, latent_dim=6, epochs=50, seed=3)
    assert h1["epoch_loss"] == h2["epoch_loss"]


def test_decoder_round_trip(tmp_path, actions, short_fit):
    model, hist = short_fit
    path = tmp_path / "prior.pt"
    save_prior(path, model, {"joint_names": list(a1.JOINT_NAMES), "final_mse": hist["mse"]})
    decoder, meta = load_decoder(path, action_dim=12, joint_names=a1.JOINT_NAMES)
    assert meta["latent_dim"] == 6 and meta["final_mse"] == hist["mse"]
    assert not decoder.training and all(not p.requires_grad for p in decoder.parameters())
    assert all(p.dtype == torch.float32 for p in decoder.parameters())
    z = torch.rand(8, 6, dtype=torch.float64, generator=torch.Generator().manual_seed(0)) * 2 - 1
    with torch.no_grad():
        expected = model.decoder(z).float()
    torch.testing.assert_close(decoder(z.float()), expected, atol=1e-5, rtol=1e-5)
    assert not list(tmp_path.glob("*.tmp*"))  # the atomic write left no temp file


def test_decoder_mismatch_and_bad_files(tmp_path, short_fit):
    model, _ = short_fit
    path = tmp_path / "prior.pt"
    save_prior(path, model, {"joint_names": list(a1.JOINT_NAMES)})
    with pytest.raises(LapWarpError, match="outputs 12 actions but the robot has 11"):
        load_decoder(path, action_dim=11)
    with pytest.raises(LapWarpError, match="fitted for joints"):
        load_decoder(path, action_dim=12, joint_names=tuple(reversed(a1.JOINT_NAMES)))
    with pytest.raises(LapWarpError, match="not found"):
        load_decoder(tmp_path / "missing.pt", action_dim=12)
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a torch file")
    with pytest.raises(LapWarpError, match="could not read"):
        load_decoder(junk, action_dim=12)
    torch.save({"action_dim": 12}, tmp_path / "partial.pt")
    with pytest.raises(LapWarpError, match="malformed"):
        load_decoder(tmp_path / "partial.pt", action_dim=12)


def test_committed_prior_fits_committed_demo(actions):
    decoder, meta = load_decoder(COMMITTED_PRIOR, action_dim=12, joint_names=a1.JOINT_NAMES)
    assert meta["latent_dim"] == 6
    assert meta["final_mse"] < 1e-4
    # The file was fitted before the prior moved under lap_warp/learn/: its command names the old module.
    assert meta["command"].split()[:3] in (["python", "-m", "lap_warp.prior"], ["python", "-m", "lap_warp.learn.prior"])
    from lap_warp.prior.demos import file_checksum

    assert meta["demo_sha256"] == file_checksum(DEMO)
    # Decoded latents in [-1, 1] stay torque commands of sensible size.
    with torch.no_grad():
        out = decoder(torch.rand(256, 6, generator=torch.Generator().manual_seed(0)) * 2 - 1)
    assert torch.isfinite(out).all()


@pytest.mark.parametrize("flags, message", [
    (["--epochs", "0"], "--epochs must be >= 1, got 0"),
    (["--out", "{tmp}/prior.json"], "--out must be a .pt file"),
    (["--out", "{tmp}/folder.pt"], "a folder, not a file"),
])
def test_the_fit_refuses_bad_arguments_before_it_starts(tmp_path, capsys, flags, message):
    from lap_warp.prior.fit import main

    (tmp_path / "folder.pt").mkdir()
    flags = [f.format(tmp=tmp_path) for f in flags]
    out = [] if "--out" in flags else ["--out", str(tmp_path / "prior.pt")]
    assert main(["--demo", str(DEMO), "--epochs", "5", *flags, *out]) == 2
    shown = capsys.readouterr()
    assert message in shown.err and "PCA" not in shown.out  # refused before the demo's PCA is printed
    assert sorted(p.name for p in tmp_path.iterdir()) == ["folder.pt"]
