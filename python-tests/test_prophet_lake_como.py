"""Cross-tool check of `lario forecast` against prophet 1.5.0 on the real Lake Como inflow.

The paper trains Prophet on 1999 (hourly, from the daily record: each day's value held for
its 24 hours) and forecasts the next 24 h. Both tools fit the same CSV; we compare the
objective, the nominal forecast and the 10th/90th percentiles of the predictive distribution.
The horizon is the ScenarioMPC FMU's (`horizon`, 24 h in the paper). Skipped only if the Lake
Como data folder is absent (lario_cosim.paths.data_dir: LARIO_DATA overrides its location).
"""
import json
import logging
import math
import subprocess

import numpy as np
import pandas as pd
import pytest

from lario_cosim import defaults, paths

DATA = paths.data_dir()
INFLOW = [DATA / "gym4real" / "water_inflow_train.csv", DATA / "gym4real" / "water_inflow_test.csv"]
RUST_SAMPLES = 10_000
PROPHET_SAMPLES = 1000  # Prophet's default uncertainty_samples

pytestmark = pytest.mark.skipif(
    not all(p.is_file() for p in INFLOW), reason=f"no Lake Como data at {DATA} (set LARIO_DATA)"
)


def daily_inflow(year):
    """The 365/366 daily inflows [m³/s] of `year` from the gym4real year-by-day files."""
    for path in INFLOW:
        table = pd.read_csv(path)
        row = table[table["year"].astype(float).astype(int) == year]
        if len(row):
            days = 366 if pd.Timestamp(year=year, month=12, day=31).day_of_year == 366 else 365
            return row.iloc[0, 1 : 1 + days].to_numpy(dtype=float)
    raise AssertionError(f"year {year} not in {INFLOW}")


def lario(binary, *args):
    return subprocess.run([str(binary), "forecast", *map(str, args)], check=True, capture_output=True, text=True)


@pytest.fixture(scope="module")
def horizon(controller_fmu):
    return defaults.start_value(controller_fmu, "horizon")


def objective(df, params, changepoints_t, y_scale, features):
    """Prophet's objective L (prophet-model.md §5.5; Stan's lp__), written out in numpy."""
    t = np.linspace(0.0, 1.0, len(df))  # regular hourly history: t_i = i/(N−1)
    k, m = params["k"], params["m"]
    delta, beta, sigma = np.asarray(params["delta"]), np.asarray(params["beta"]), params["sigma_obs"]
    cp = np.asarray(changepoints_t)
    trend = k * t + m + (np.maximum(t[:, None] - cp[None, :], 0.0) * delta).sum(axis=1)
    mu = trend + features @ beta
    ssr = float(((df["y"].to_numpy() / y_scale - mu) ** 2).sum())
    return (-k * k / 50 - m * m / 50 - np.abs(delta).sum() / 0.05 - 2 * sigma * sigma
            - (beta ** 2).sum() / (2 * 10.0 ** 2) - len(df) * math.log(sigma) - ssr / (2 * sigma * sigma))


@pytest.fixture(scope="module")
def runs(tmp_path_factory, lario_bin, horizon):
    from prophet import Prophet

    logging.getLogger("prophet").setLevel(logging.WARNING)
    logging.getLogger("cmdstanpy").setLevel(logging.WARNING)
    tmp = tmp_path_factory.mktemp("lake_como")
    daily = daily_inflow(1999)
    assert len(daily) == 365 and np.isfinite(daily).all()
    ds = pd.date_range("1999-01-01 00:00:00", periods=365 * 24, freq="h")
    df = pd.DataFrame({"ds": ds, "y": np.repeat(daily, 24)})
    hourly_csv = tmp / "inflow_1999_hourly.csv"
    df.to_csv(hourly_csv, index=False, date_format="%Y-%m-%d %H:%M:%S", float_format="%.10g")
    daily_csv = tmp / "inflow_1999_daily.csv"
    pd.DataFrame({"ds": pd.date_range("1999-01-01", periods=365, freq="D"), "y": daily}).to_csv(
        daily_csv, index=False, date_format="%Y-%m-%d")
    df = pd.read_csv(hourly_csv)  # Prophet fits exactly what the Rust reader sees

    model = Prophet()
    model.fit(df)
    future = model.make_future_dataframe(periods=horizon, freq="h", include_history=False)
    forecast = model.predict(future)
    np.random.seed(1)
    samples = model.predictive_samples(future)["yhat"]  # horizon × 1000
    seasonal = model.make_all_seasonality_features(model.history)
    prophet = {
        "params": {p: model.params[p].reshape(-1).tolist() for p in ("delta", "beta")}
        | {p: float(model.params[p].reshape(-1)[0]) for p in ("k", "m", "sigma_obs")},
        "lp__": float(model.params["lp__"].reshape(-1)[0]),
        "yhat": forecast["yhat"].to_numpy(),
        "ds": forecast["ds"].dt.strftime("%Y-%m-%dT%H:%M:%S").tolist(),
        "samples": samples,
        "y_scale": float(model.y_scale),
        "changepoints_t": np.asarray(model.changepoints_t).tolist(),
        "features": seasonal[0].to_numpy(),
        "feature_names": list(seasonal[0].columns),
    }
    out = tmp / "rust.json"
    # Prophet's model is prophet-hourly (the command's default is the controller's model).
    lario(lario_bin, "--history", hourly_csv, "--scenario-model", "prophet-hourly", "--horizon", horizon,
          "--scenario-count", RUST_SAMPLES, "--path-seed", 1, "--no-clip", "--out", out)
    rust = json.loads(out.read_text())
    out_daily = tmp / "rust_daily.json"
    lario(lario_bin, "--history", daily_csv, "--scenario-model", "prophet-hourly", "--hold-hourly", "--horizon",
          horizon, "--scenario-count", 100, "--path-seed", 1, "--no-clip", "--out", out_daily)
    return df, prophet, rust, json.loads(out_daily.read_text())


def test_same_model_setup(runs):
    _, prophet, rust, _ = runs
    assert rust["n_rows"] == 8760
    assert rust["feature_names"] == prophet["feature_names"]  # weekly + daily, no yearly
    assert rust["y_scale"] == pytest.approx(prophet["y_scale"], rel=1e-15)
    np.testing.assert_allclose(rust["changepoints_t"], prophet["changepoints_t"], rtol=0, atol=1e-15)
    assert rust["ds"] == prophet["ds"]


def test_log_posterior_at_least_prophets(runs):
    df, prophet, rust, _ = runs
    args = (prophet["changepoints_t"], prophet["y_scale"], prophet["features"])
    lp_prophet = objective(df, prophet["params"], *args)
    lp_rust_here = objective(df, rust["params"], *args)
    # Our numpy objective reproduces Stan's lp__ (printed to 8 significant digits).
    assert lp_prophet == pytest.approx(prophet["lp__"], abs=1e-8 * abs(prophet["lp__"]) + 1e-3)
    # And the Rust-reported lp (same formula, other summation order): agreement to ~1e-9.
    assert rust["log_posterior"] == pytest.approx(lp_rust_here, rel=1e-9)
    # The exact MAP is at least as good as Prophet's L-BFGS stopping point.
    assert lp_rust_here >= lp_prophet, (lp_rust_here, lp_prophet)


def test_nominal_forecast_agrees(runs):
    _, prophet, rust, _ = runs
    yhat_gap = np.abs(np.asarray(rust["yhat"]) - prophet["yhat"])
    sigma_y = rust["params"]["sigma_obs"] * rust["y_scale"]
    # Both are (approximations of) the same MAP; Prophet's L-BFGS stops early (spec §6.3,
    # 0.02 % of y_scale on the fixture). We allow 0.5 % of y_scale and 5 % of the noise sd:
    # differences far below the spread the scenarios carry (σ·y_scale).
    assert yhat_gap.max() <= 5e-3 * rust["y_scale"], yhat_gap.max()
    assert yhat_gap.max() <= 0.05 * sigma_y, (yhat_gap.max(), sigma_y)
    # (σ itself is not compared here: on this series Prophet's L-BFGS stops ~10 lp units below
    # the maximum, which moves σ by ~1 % and mean|δ| by ~25 %; the fixture test checks σ and
    # mean|δ| where Prophet is close to the optimum. What the scenarios use of σ and δ is
    # checked through the predictive percentiles below.)


def quantile_sd(values, q, n):
    """MC sd of a q-quantile from n draws, sqrt(q(1−q)/n)/f(x_q), f from a ±0.05 quantile difference."""
    lo, hi = np.quantile(values, [max(q - 0.05, 0.0), min(q + 0.05, 1.0)])
    return math.sqrt(q * (1 - q) / n) * (hi - lo) / 0.1


def test_predictive_percentiles_agree(runs, horizon):
    _, prophet, rust, _ = runs
    ours = np.asarray(rust["samples"]).T  # horizon × RUST_SAMPLES
    assert ours.shape == (horizon, RUST_SAMPLES)
    theirs = prophet["samples"]
    gap = np.abs(np.asarray(rust["yhat"]) - prophet["yhat"])
    for q, key in ((0.1, "p10"), (0.9, "p90")):
        np.testing.assert_allclose(rust[key], np.percentile(ours, 100 * q, axis=1), rtol=1e-12)
        theirs_q = np.percentile(theirs, 100 * q, axis=1)
        for h in range(horizon):
            sd = math.hypot(quantile_sd(ours[h], q, PROPHET_SAMPLES), quantile_sd(ours[h], q, RUST_SAMPLES))
            # Two independent MC estimates: 4.5 sd (48 comparisons; P(any > 4.5 sd) ≈ 3e-4)
            # plus the gap of the two point forecasts.
            assert abs(rust[key][h] - theirs_q[h]) <= 4.5 * sd + gap[h], (key, h, rust[key][h], theirs_q[h], sd)
    # The interval width averaged over the 24 h (MC noise averages out): within 5 %.
    width_ours = np.mean(np.asarray(rust["p90"]) - rust["p10"])
    width_theirs = np.mean(np.percentile(theirs, 90, axis=1) - np.percentile(theirs, 10, axis=1))
    assert width_ours == pytest.approx(width_theirs, rel=0.05)


def test_daily_csv_held_hourly_is_the_same_history(runs):
    _, _, rust, rust_daily = runs
    assert rust_daily["n_rows"] == 8760
    assert rust_daily["yhat"] == rust["yhat"]
    assert rust_daily["params"] == rust["params"]
