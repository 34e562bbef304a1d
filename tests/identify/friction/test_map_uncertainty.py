"""Honest uncertainty of the friction-velocity map where the data cannot fix it: the profile likelihood
over vs (Venzon & Moolgavkar 1988), offsets pooled when an offset per log would fit the map exactly,
and the cluster-robust covariance with fewer clusters than parameters."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from servopneu.identify.friction.static import fit_static
from servopneu.identify.friction.uncertainty import cluster_covariance
from servopneu.plant import LuGre

#: the sticky rig's friction and a soft-seal truth of the tests (values the pipeline never saw)
STICKY = LuGre(sigma0=1e5, sigma1=93.0, sigma2=116.8, Fc=42.77, Fs=50.05, vs=0.010)
SEAL = LuGre(sigma0=6e3, sigma1=60.0, sigma2=35.0, Fc=18.0, Fs=26.0, vs=0.025)


def _points(truth: LuGre, speeds: np.ndarray, noise: float, seed: int, offset_sd: float = 0.0) -> pd.DataFrame:
    """One log per speed, out and back (as motion runs record them), each with its own force offset."""
    rng = np.random.default_rng(seed)
    rows = []
    for k, v in enumerate(speeds):
        b = rng.normal(0.0, offset_sd) if offset_sd else 0.0
        for vv in (v, -v):
            rows.append({"log": f"log{k}", "t0": 0.0, "t1": 1.0, "v": vv, "friction_std": 0.0, "samples": 100,
                         "friction": float(truth.steady_state(vv)) + b + rng.normal(0.0, noise)})
    return pd.DataFrame(rows)


def _stderr(fit, name: str) -> float:
    """What the pipeline floors the joint stderr with: the larger of linearised and profile."""
    return max(fit.result[name].stderr or 0.0, fit.profile_stderr.get(name, 0.0))


@pytest.mark.parametrize("truth", [STICKY, SEAL], ids=["sticky", "seal"])
def test_map_logged_only_above_vs_says_vs_and_fs_are_free(truth: LuGre) -> None:
    # the quick data set's design: four speeds from 1.5 vs up, an offset per log (sensor drift): 8
    # points for 4 map parameters + 4 offsets fit exactly; before, that gave no stderr and the joint
    # stage reported Fs -13 % +- 0.1 %, vs +469 % +- 0.1 %
    speeds = 1.5 * truth.vs * np.array([1.0, 10 / 3, 10.0, 80 / 3])
    fit = fit_static(_points(truth, speeds, 0.1, seed=9, offset_sd=0.25), offsets=True)
    assert fit.offset_mode == "pooled"
    assert fit.result.ndata - fit.result.nvarys == 3
    assert any(w.startswith("vs and Fs are not determined by the map") for w in fit.warnings)
    for name in ("vs", "Fs"):
        assert _stderr(fit, name) >= fit.values[name]
        assert abs(fit.values[name] - getattr(truth, name)) < 3 * _stderr(fit, name)
    for name in ("Fc", "sigma2"):
        assert abs(fit.values[name] - getattr(truth, name)) < 3 * _stderr(fit, name), name


@pytest.mark.parametrize("truth", [STICKY, SEAL], ids=["sticky", "seal"])
def test_map_profile_equals_the_linearised_interval_where_vs_is_sampled(truth: LuGre) -> None:
    # speeds from vs/5 to 40 vs: the map is nearly linear in its parameters there, where the profile
    # interval is the linearised one times t_dof(0.8413) = sqrt(F_{1,dof}(0.683)) (exact for a linear model)
    speeds = truth.vs * np.geomspace(0.2, 40.0, 14)
    fit = fit_static(_points(truth, speeds, 0.05, seed=4))
    dof = fit.result.ndata - fit.result.nvarys
    expected = np.sqrt(stats.f.ppf(0.6827, 1, dof)) * fit.result["vs"].stderr
    assert not any(w.startswith("vs and Fs are not determined") for w in fit.warnings)
    # the grid's spacing (24 per decade, 10 %) limits the half-width's resolution
    assert fit.profile_stderr["vs"] == pytest.approx(expected, rel=0.3)
    assert fit.values["vs"] == pytest.approx(truth.vs, rel=0.15)


def test_map_keeps_an_offset_per_log_while_degrees_of_freedom_remain() -> None:
    fit = fit_static(_points(SEAL, SEAL.vs * np.geomspace(0.3, 20.0, 8), 0.05, seed=2, offset_sd=0.3),
                     offsets=True)
    assert fit.offset_mode == "per-log" and len(set(fit.offsets.values())) == 8


def test_cluster_covariance_with_fewer_clusters_than_parameters_keeps_every_variance() -> None:
    # 3 clusters, 4 parameters: the clusters' meat has rank <= 2 (the scores sum to zero at the optimum),
    # so two combinations get zero variance; the windows (fine clusters) fill them, the coarse
    # variances are kept where larger
    rng = np.random.default_rng(11)
    X = rng.normal(size=(300, 4))
    y = X @ np.array([1.0, -2.0, 0.5, 3.0]) + rng.normal(size=300)
    b = np.linalg.lstsq(X, y, rcond=None)[0]
    r = X @ b - y
    coarse = [np.arange(100 * i, 100 * i + 100) for i in range(3)]
    fine = [np.arange(10 * i, 10 * i + 10) for i in range(30)]
    alone = cluster_covariance(X, r, coarse)
    assert np.linalg.matrix_rank(alone, tol=1e-10 * np.abs(alone).max()) <= 2
    cov = cluster_covariance(X, r, coarse, fine=fine)
    sd, sd_fine, sd_coarse = (np.sqrt(np.diag(c)) for c in (cov, cluster_covariance(X, r, fine), alone))
    assert np.all(np.linalg.eigvalsh(cov) > 0)
    assert np.allclose(sd, np.maximum(sd_fine, sd_coarse))
    # iid noise: the fine clusters' stderr is the classical s^2 (X^T X)^-1 one within sampling error
    classical = np.sqrt(np.diag(np.sum(r ** 2) / (300 - 4) * np.linalg.inv(X.T @ X)))
    assert sd_fine == pytest.approx(classical, rel=0.35)
