import numpy as np
import pytest
import torch

from models.features import prefix_features, wavelet_energy
from models.lm import flat_parameters, levenberg_marquardt
from models.nets import SpNN, StNN, TanhNet, seeded_net
from models.registry import load
from models.segments import Segment
from tests.unit.synthetic_segments import synthetic_segments


def blobs(n=60, seed=0):
    g = torch.Generator().manual_seed(seed)
    X = torch.cat(
        [
            torch.randn(n, 2, generator=g, dtype=torch.float64) + 2.0,
            torch.randn(n, 2, generator=g, dtype=torch.float64) - 2.0,
        ]
    )
    y = torch.cat([torch.ones(n, dtype=torch.float64), -torch.ones(n, dtype=torch.float64)])
    return X, y


def test_lm_drives_the_loss_down_on_a_separable_problem_and_reproduces_bitwise():
    X, y = blobs()
    Xv, yv = blobs(20, seed=1)
    nets = [seeded_net(2, 5, seed=11), seeded_net(2, 5, seed=11)]
    results = [levenberg_marquardt(net, X, y, X_val=Xv, y_val=yv, epochs=60) for net in nets]
    r = results[0]
    assert r.train_mse[-1] < 0.1 * r.train_mse[0]
    assert all(b <= a for a, b in zip(r.train_mse, r.train_mse[1:]))  # LM only accepts descents
    with torch.no_grad():
        assert torch.all(torch.sign(nets[0](X).reshape(-1)) == y)
    assert torch.equal(flat_parameters(nets[0]), flat_parameters(nets[1]))
    assert results[1].train_mse == r.train_mse
    other = seeded_net(2, 5, seed=12)
    levenberg_marquardt(other, X, y, X_val=Xv, y_val=yv, epochs=60)
    assert not torch.equal(flat_parameters(other), flat_parameters(nets[0]))


def test_one_lm_step_on_a_linear_model_is_the_least_squares_solution():
    # For ŷ = Xw + b the residual is linear: one step with μ → 0 is the Gauss–Newton = least-squares solve.
    g = torch.Generator().manual_seed(3)
    X = torch.randn(40, 3, generator=g, dtype=torch.float64)
    y = (
        X @ torch.tensor([1.5, -2.0, 0.3], dtype=torch.float64)
        + 0.7
        + 0.1 * torch.randn(40, generator=g, dtype=torch.float64)
    )
    lin = torch.nn.Linear(3, 1, dtype=torch.float64)
    levenberg_marquardt(lin, X, y, mu=1e-12, epochs=1)
    A = np.column_stack([X.numpy(), np.ones(40)])
    ref = np.linalg.lstsq(A, y.numpy(), rcond=None)[0]
    np.testing.assert_allclose(np.r_[lin.weight.detach().numpy().ravel(), lin.bias.item()], ref, rtol=1e-8)


def test_early_stopping_returns_the_best_validation_parameters():
    X, y = blobs(15)
    g = torch.Generator().manual_seed(5)
    Xv = torch.randn(30, 2, generator=g, dtype=torch.float64)
    yv = torch.sign(torch.randn(30, generator=g, dtype=torch.float64))  # noise labels: val gets worse
    net = seeded_net(2, 20, seed=0)
    r = levenberg_marquardt(net, X, y, X_val=Xv, y_val=yv, epochs=200, max_fail=6)
    with torch.no_grad():
        final_val = float(((net(Xv).reshape(-1) - yv) ** 2).mean())
    assert final_val == pytest.approx(min(r.val_mse))
    if r.stop_reason == "max_fail":
        assert r.epochs - r.best_epoch == 6


@pytest.fixture(scope="module")
def segs():
    return synthetic_segments(20, seed=2)


@pytest.mark.parametrize("cls", [StNN, SpNN])
@pytest.mark.parametrize("mode", ["whole", "prefixes"])
def test_net_classifier_fit_save_load(cls, mode, segs, tmp_path):
    clf = cls(mode=mode, seed=1, epochs=40).fit(segs)
    n_vec = clf.metadata["n_vectors"]
    assert n_vec == len(segs) if mode == "whole" else n_vec > 5 * len(segs)
    times = np.arange(0.01, 2.5, 0.035)
    s = clf.score_over_time(segs[0], times)
    assert s.shape == times.shape and np.all(np.abs(s) <= 1)
    clf.save(tmp_path / "net.npz")
    again = load(tmp_path / "net.npz")
    assert type(again) is cls and again.metadata["params"]["mode"] == mode
    for seg in segs[:3]:
        np.testing.assert_array_equal(again.score_over_time(seg, times), clf.score_over_time(seg, times))
    assert "torch" in again.metadata["versions"]


def test_scores_are_the_net_on_prefix_features_and_causal(segs):
    clf = StNN(seed=0, epochs=20).fit(segs)
    seg = segs[1]
    x = prefix_features(seg.force)[299]
    with torch.no_grad():
        ref = clf.net_(torch.from_numpy((x - clf.x_mean_) / clf.x_std_)[None]).item()
    assert clf.score_over_time(seg, np.array([0.3]))[0] == pytest.approx(ref, rel=1e-12)
    assert clf.predict_one(x) == pytest.approx(ref, rel=1e-12)  # numpy online path = torch
    sp = SpNN(seed=0, epochs=20).fit(segs)
    with torch.no_grad():
        xr = (wavelet_energy(seg.force[:300]) - sp.x_mean_) / sp.x_std_
        assert sp.score_over_time(seg, np.array([0.3]))[0] == pytest.approx(sp.net_(torch.from_numpy(xr)[None]).item())
    changed = Segment(**{**seg.__dict__, "force": seg.force.copy()})
    changed.force[300:] *= 3
    t = np.array([0.05, 0.2, 0.3])
    for c in (clf, sp):
        np.testing.assert_array_equal(c.score_over_time(changed, t), c.score_over_time(seg, t))


def test_normalisation_uses_training_vectors_only(segs):
    clf = StNN(seed=0, epochs=5, holdout=0.0, mode="whole").fit(segs[:20])  # one vector per whole segment
    feats = np.array([prefix_features(s.force)[-1] for s in segs[:20]])
    np.testing.assert_allclose(clf.x_mean_, feats.mean(axis=0), rtol=1e-12)
    np.testing.assert_allclose(clf.x_std_, feats.std(axis=0), rtol=1e-12)


def test_bad_parameters_are_named():
    with pytest.raises(ValueError, match="mode"):
        StNN(mode="sometimes")
    with pytest.raises(ValueError, match="holdout"):
        SpNN(holdout=1.5)
    assert isinstance(seeded_net(7, 15, 0), TanhNet)


def test_a_fourth_classifier_registers_and_round_trips(segs, tmp_path):
    from models.base import BaseClassifier, prefix_lengths
    from models.registry import CLASSIFIERS, create, get, register

    class MeanForce(BaseClassifier):
        name = "mean_force_test"

        def fit(self, segments):
            self.offset = float(np.mean([s.force.mean() for s in segments]))
            self._fitted_metadata(segments)
            return self

        def score_over_time(self, segment, times):
            n = prefix_lengths(times, segment.n)
            return np.cumsum(segment.force)[n - 1] / n - self.offset

        def _get_state(self):
            return {"offset": np.array(self.offset)}

        def _set_state(self, arrays):
            self.offset = float(arrays["offset"])

    register(MeanForce)
    try:
        clf = create("mean_force_test").fit(segs)
        clf.save(tmp_path / "m.npz")
        again = load(tmp_path / "m.npz")
        assert type(again) is MeanForce
        t = np.array([0.01, 0.5, 5.0])
        np.testing.assert_array_equal(again.score_over_time(segs[0], t), clf.score_over_time(segs[0], t))
        assert again.score_over_time(segs[0], t)[-1] == pytest.approx(segs[0].force.mean() - clf.offset)
    finally:
        CLASSIFIERS.pop("mean_force_test", None)
    with pytest.raises(ValueError, match="unknown"):
        get("mean_force_test")
