//! Numbers that come from elsewhere, in one place, each with its source.
//!
//! "Paper" is Cestari, Castelletti & Formentin, "Scenario-based model predictive control of
//! water reservoir systems" (arXiv 2309.00373; `../shared/reference/scenario-mpc-paper.tex`).
//! "lake-como-model.md" is `../shared/docs/lake-como-model.md`, which cites the Politecnico di
//! Milano Lake Como simulator (repository `mxgiuliani00/LakeComo`, "MG") line by line.

/// Control and integration step [s]. Paper eq. (MPC): `s(t+1) = s(t) + 3600 (q(t) − u(t))`;
/// MG `src/lake.cpp` l.27 integrates in 3600 s sub-steps.
pub const CONTROL_STEP_S: f64 = 3600.0;

/// Prediction horizon H [steps]. Paper eq. (MPC), "H = 24".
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

/// Weight c_d of the dry cost in the a-posteriori metric J(t). Paper eq. (non-linear cost).
pub const DRY_COST_WEIGHT_CD: f64 = 1e3;

/// Closed-loop length of the paper's case [h]. Paper §4, "T = 2160 h, 3 months".
pub const PAPER_CASE_HOURS: usize = 2160;

/// Start of the paper's case, FMI time 0. Paper §4, "starting from 01-01-2000".
pub const PAPER_CASE_START: &str = "2000-01-01T00:00:00";

/// Lake surface [m²], constant. lake-como-model.md §1: MG `src/model_lakecomo.cpp` l.42.
pub const LAKE_AREA_M2: f64 = 145.9e6;

/// Level of zero storage h0 [m, Malgrate gauge]. lake-como-model.md §3.2: MG `src/lakecomo.cpp` l.26-36.
pub const LAKE_H0_M: f64 = -0.5;

/// Static dry ("low-level") threshold h_D [m]. lake-como-model.md §1: EILab `model_lakecomo2023.cpp` l.67.
/// The paper does not state h_D; this is the Polimi simulator's value.
pub const DRY_LEVEL_M: f64 = -0.2;

/// Flood threshold h_flo [m]. lake-como-model.md §1: MG `src/model_lakecomo.cpp` l.62.
pub const FLOOD_LEVEL_M: f64 = 1.24;

/// Minimum environmental flow (MEF, "DMV") [m³/s], every day. MG `data/MEF_como.txt`.
pub const ENVIRONMENTAL_FLOW_M3S: f64 = 5.0;

/// Rating curve `C_r (h − α)^β`: C_r, α, β. lake-como-model.md §3.3: MG `src/lakecomo.cpp` l.44-73.
pub const RATING_COEFF_M3S: f64 = 33.37;
/// Rating-curve offset α [m].
pub const RATING_OFFSET_M: f64 = -2.5;
/// Rating-curve exponent β [-].
pub const RATING_EXPONENT: f64 = 2.015;

/// Level above which the minimum release is the rating curve [m]. MG `src/lakecomo.cpp` l.44-58.
pub const FREE_SPILL_LEVEL_M: f64 = 1.25;

/// Linear max-release branch between h0 and −0.40 m: slope [m³/s per m], intercept [m³/s],
/// upper level [m]. MG `src/lakecomo.cpp` l.60-73.
pub const LINEAR_BRANCH_SLOPE: f64 = 1488.1;
/// Intercept of the linear branch [m³/s].
pub const LINEAR_BRANCH_INTERCEPT_M3S: f64 = 744.05;
/// Upper level of the linear branch [m].
pub const LINEAR_BRANCH_TOP_M: f64 = -0.40;

/// Release decision range [m³/s]: 0 to the rating curve at h = 1.3 m.
/// MG `test/settings_lakeComoEMODPS.txt` l.29, `0.0 491.61`.
pub const RELEASE_MAX_M3S: f64 = 491.61;
/// Lower end of the release decision range [m³/s].
pub const RELEASE_MIN_M3S: f64 = 0.0;

/// Observed level on 2000-01-01 [m]. gym4real `water_level_train.csv`; SOURCE.md §A.4.
pub const LEVEL_2000_01_01_M: f64 = 0.025;
