//! Numbers that come from elsewhere, in one place, each with its source.
//!
//! "Paper" is Cestari, Castelletti & Formentin, "Scenario-based model predictive control of
//! water reservoir systems" (arXiv 2309.00373; `../shared/reference/scenario-mpc-paper.tex`).
//! "lake-como-model.md" is `../shared/docs/lake-como-model.md`, which cites the Politecnico di
//! Milano Lake Como simulator (repository `mxgiuliani00/LakeComo`, "MG") line by line.

/// Control and integration step \[s\]. Paper eq. (MPC): `s(t+1) = s(t) + 3600 (q(t) − u(t))`;
/// MG `src/lake.cpp` l.27 integrates in 3600 s sub-steps.
pub const CONTROL_STEP_S: f64 = 3600.0;

/// Prediction horizon H \[steps\]. Paper eq. (MPC), "H = 24".
pub const HORIZON_STEPS: usize = 24;

/// Scenario count K*. Paper eq. (MPC) and §3.1, "K* = 380" (ε = 0.2, β = 1e-6).
pub const SCENARIO_COUNT: usize = 380;

/// Tolerated violation ε of the chance constraints. Paper §3.1, "ε = 0.2".
pub const SCENARIO_EPSILON: f64 = 0.2;

/// Confidence parameter β. Paper §3.1, "β = 10^-6".
pub const SCENARIO_BETA: f64 = 1e-6;

/// Weight c of the storage terms. Paper eq. (MPC), "c = 10^-4".
pub const STORAGE_WEIGHT_C: f64 = 1e-4;

/// Weight λ of the demand term. Paper eq. (MPC) has λ = 1 (the term has no factor).
pub const DEMAND_WEIGHT_LAMBDA: f64 = 1.0;

/// Closed-loop length of the paper's case \[h\]. Paper §4, "T = 2160 h, 3 months".
pub const PAPER_CASE_HOURS: usize = 2160;

/// Start of the paper's case, FMI time 0. Paper §4, "starting from 01-01-2000".
pub const PAPER_CASE_START: &str = "2000-01-01T00:00:00";

/// Lake surface \[m²\], constant. lake-como-model.md §1: MG `src/model_lakecomo.cpp` l.42.
pub const LAKE_AREA_M2: f64 = 145.9e6;

/// Level of zero storage h0 [m, Malgrate gauge]. lake-como-model.md §3.2: MG `src/lakecomo.cpp` l.26-36.
pub const LAKE_H0_M: f64 = -0.5;

/// Lowest level the Reservoir simulates, below h0 (negative regulated storage) \[m\].
/// h0 is the zero of the regulated storage, not the bottom of the lake (lake-como-model.md,
/// "Observed levels below h0"): the daily record has 109 days below it, down to −0.705 m on
/// 1984-02-13 (gym4real `water_level_train.csv`). No source gives the lake's bathymetry, and
/// the lake model holds the area constant (145.9 km², lake-como-model.md §3.2), so the model
/// is backed by observations down to that minimum only. The floor is that minimum lowered to
/// the round −1.0 m, a margin of 0.295 m for hourly levels below the record's daily means and
/// for what-if runs drier than 1984. Lake Como is hundreds of metres deep, so this bounds the
/// model's validity, not the water; at it the ideal actuator stops releasing (the release
/// curves already give nothing at or below h0).
pub const LEVEL_FLOOR_M: f64 = -1.0;

/// Static dry ("low-level") threshold h_D \[m\]. lake-como-model.md §1: EILab `model_lakecomo2023.cpp` l.67.
/// The paper does not state h_D; this is the Polimi simulator's value.
pub const DRY_LEVEL_M: f64 = -0.2;

/// Flood threshold h_flo \[m\]. lake-como-model.md §1: MG `src/model_lakecomo.cpp` l.62.
pub const FLOOD_LEVEL_M: f64 = 1.24;

/// Minimum environmental flow (MEF, "DMV") [m³/s], every day. MG `data/MEF_como.txt`.
pub const ENVIRONMENTAL_FLOW_M3S: f64 = 5.0;

/// Rating curve `C_r (h − α)^β`: C_r, α, β. lake-como-model.md §3.3: MG `src/lakecomo.cpp` l.44-73.
pub const RATING_COEFF_M3S: f64 = 33.37;
/// Rating-curve offset α \[m\].
pub const RATING_OFFSET_M: f64 = -2.5;
/// Rating-curve exponent β [-].
pub const RATING_EXPONENT: f64 = 2.015;

/// Level above which the minimum release is the rating curve \[m\]. MG `src/lakecomo.cpp` l.44-58.
pub const FREE_SPILL_LEVEL_M: f64 = 1.25;

/// Linear max-release branch between h0 and −0.40 m: slope [m³/s per m], intercept [m³/s],
/// upper level \[m\]. MG `src/lakecomo.cpp` l.60-73.
pub const LINEAR_BRANCH_SLOPE: f64 = 1488.1;
/// Intercept of the linear branch [m³/s].
pub const LINEAR_BRANCH_INTERCEPT_M3S: f64 = 744.05;
/// Upper level of the linear branch \[m\].
pub const LINEAR_BRANCH_TOP_M: f64 = -0.40;

/// Release decision range [m³/s]: 0 to the rating curve at h = 1.3 m.
/// MG `test/settings_lakeComoEMODPS.txt` l.29, `0.0 491.61`.
pub const RELEASE_MAX_M3S: f64 = 491.61;
/// Lower end of the release decision range [m³/s].
pub const RELEASE_MIN_M3S: f64 = 0.0;

/// Observed level on 2000-01-01 \[m\]. gym4real `water_level_train.csv`; SOURCE.md §A.4.
pub const LEVEL_2000_01_01_M: f64 = 0.025;

// ---------------------------------------------------------------------------------------------
// Physical ranges of the FMUs' measured inputs and tables (README, "Inputs outside their
// physical range"): declared as the variables' min and max, enforced by the FMI core at every
// set; the tables' values are checked against the same ranges when they are read.
// ---------------------------------------------------------------------------------------------

/// The range of a lake level \[m, on the gauge\]: the range every level parameter of both FMUs
/// already has (`level_start`, `h0`, `dry_level`, `flood_level`, `level_floor`). Lake Como's
/// daily record spans −0.705 m to 2.640 m (SOURCE.md §A, `water_level_train.csv`); a level
/// outside ±10 m is a wrong unit or datum (centimetres, or metres above sea level), not a
/// measurement.
pub const LEVEL_RANGE_M: (f64, f64) = (-10.0, 10.0);

/// The largest flow an inflow or demand may be \[m³/s\] (inputs and tables): the bound the
/// ensemble inputs already had, far above any river's flow (Lake Como's largest daily mean
/// inflow in the record is 1849.7 m³/s, SOURCE.md §A), so that only a wrong unit (m³/h is
/// 3600 times m³/s) or a corrupt value is refused. Flows are at least 0: the record's inflows
/// and demands are all positive (minimum 3.2 m³/s, `water_inflow_train.csv`).
pub const FLOW_MAX_M3S: f64 = 1e6;

// ---------------------------------------------------------------------------------------------
// Scenario generator (src/forecast): Prophet's defaults. Source: prophet 1.5.0,
// `python/prophet/forecaster.py` (constructor defaults, `set_auto_seasonalities`,
// `sample_predictive_trend_vectorized`) and `stan/prophet.stan` (priors), as summarised in
// `../shared/docs/prophet-model.md` §3–§7.
// ---------------------------------------------------------------------------------------------

/// Number of potential changepoints. Prophet constructor, `n_changepoints=25` (spec §3).
pub const PROPHET_N_CHANGEPOINTS: usize = 25;

/// Fraction of the history rows that may hold changepoints. Prophet `changepoint_range=0.8` (§3).
pub const PROPHET_CHANGEPOINT_RANGE: f64 = 0.8;

/// Laplace prior scale τ of the rate changes δ. Prophet `changepoint_prior_scale=0.05` (§3, §5.4).
pub const PROPHET_CHANGEPOINT_PRIOR_SCALE: f64 = 0.05;

/// Normal prior sd of every seasonal coefficient β. Prophet `seasonality_prior_scale=10.0` (§4.1).
pub const PROPHET_SEASONALITY_PRIOR_SCALE: f64 = 10.0;

/// Normal prior sd of the base rate k and of the offset m. `prophet.stan`: `k ~ normal(0, 5)`,
/// `m ~ normal(0, 5)` (spec §5.4).
pub const PROPHET_TREND_PRIOR_SD: f64 = 5.0;

/// Half-normal prior sd of the noise σ. `prophet.stan`: `sigma_obs ~ normal(0, 0.5)` (§5.4).
pub const PROPHET_SIGMA_PRIOR_SD: f64 = 0.5;

/// σ reported for a constant series, where Prophet skips the fit. `fit`, `sigma_obs = 1e-9` (§2.3).
pub const PROPHET_CONSTANT_SERIES_SIGMA: f64 = 1e-9;

/// Added to mean|δ| to form the Laplace scale of simulated rate changes.
/// `sample_predictive_trend_vectorized`, `np.mean(np.abs(deltas)) + 1e-8` (spec §7.4).
pub const PROPHET_LAPLACE_SCALE_EPSILON: f64 = 1e-8;

/// Yearly seasonality: period \[days\], Fourier order, and the minimum span \[days\] for `'auto'`.
/// `set_auto_seasonalities` / `parse_seasonality_args` (spec §4.1 table).
pub const PROPHET_YEARLY: (f64, usize, f64) = (365.25, 10, 730.0);
/// Weekly seasonality: period \[days\], order, minimum span \[days\]; also needs min gap < 7 days.
pub const PROPHET_WEEKLY: (f64, usize, f64) = (7.0, 3, 14.0);
/// Daily seasonality: period \[days\], order, minimum span \[days\]; also needs min gap < 1 day.
pub const PROPHET_DAILY: (f64, usize, f64) = (1.0, 4, 2.0);

/// Predictive interval width; the intervals are the 10th and 90th percentiles.
/// Prophet `interval_width=0.80` (spec §7.2).
pub const PROPHET_INTERVAL_WIDTH: f64 = 0.8;

/// Predictive paths Prophet draws by default. Prophet `uncertainty_samples=1000` (spec §7.3).
pub const PROPHET_UNCERTAINTY_SAMPLES: usize = 1000;

/// Years of the climatology, the deterministic MPC's inflow proxy. Paper §4 (list of
/// strategies): "the average water inflow per day across years: 1946-1999".
pub const CLIMATOLOGY_YEARS: (i32, i32) = (1946, 1999);

/// Initial Prophet training window W₀, one year. Paper §3.3: "initialized using one year
/// W₀: 01-01-1999 - 31-12-1999".
pub const TRAINING_WINDOW_YEAR: i32 = 1999;

/// The years the gym4real data set holds out as test years (Daveonwave/gym4ReaL dam data;
/// ../shared/data/lake_como/SOURCE.md, section A). Forecast verification and the Monte Carlo
/// campaign's record windows use them; every setting is chosen on the other years.
pub const RECORD_TEST_YEARS: [i32; 13] = [
    1950, 1952, 1961, 1966, 1970, 1971, 1974, 1994, 1996, 1998, 2007, 2009, 2010,
];
