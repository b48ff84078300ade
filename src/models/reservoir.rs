//! The Reservoir FMU: Lake Como's mass balance with the Politecnico di Milano simulator's
//! release constraints. Every default comes from [`crate::constants`], which cites
//! `../shared/docs/lake-como-model.md`.
//!
//! - storage s = area·(h − h0);
//! - s += Δ·(q − r) in sub-steps Δ ≤ `max_substep` (MG `src/lake.cpp` l.25-60: 24 hourly
//!   sub-steps a day, the decision held, the release re-clipped every sub-step);
//! - r = min(max_release(h), max(min_release(h), u)) (MG `src/lake.cpp` l.62-71), or with
//!   `ideal_actuator` r = max(u, 0);
//! - in both modes r is further limited to the water above the floor in the sub-step,
//!   (s − s_floor)/Δ + q with s_floor = area·(`level_floor` − h0) < 0, so the level never
//!   goes below `level_floor` ([`crate::constants::LEVEL_FLOOR_M`]). Levels below h0 are
//!   negative regulated storage: h0 is the zero of the regulated storage, not the bottom of
//!   the lake, and the record goes below it. The real curves release nothing at or below h0,
//!   so only the ideal actuator, or a negative inflow, takes the lake below it.

use serde::{Deserialize, Serialize};

use super::resource_files;
use crate::constants as k;
use crate::data::timeseries::StepTable;
use crate::fmi2::model::{
    var, Causality::*, Dependencies, FmuModel, Log, ModelInfo, Resources, Start, StepOutcome,
    Variability::*, Variable,
};
use crate::time::{epoch_seconds, parse_timestamp};

/// Value references (Real unless noted).
pub mod vr {
    /// Input: release decision u [m³/s].
    pub const RELEASE_DECISION: u32 = 0;
    /// Input: inflow q [m³/s].
    pub const INFLOW: u32 = 1;
    /// Output: level h \[m\].
    pub const LEVEL: u32 = 2;
    /// Output: storage s \[m³\].
    pub const STORAGE: u32 = 3;
    /// Output: mean actual release over the last step [m³/s].
    pub const RELEASE: u32 = 4;
    /// Output: mean inflow over the last step [m³/s].
    pub const INFLOW_MEAN: u32 = 5;
    /// Parameter: start level \[m\].
    pub const LEVEL_START: u32 = 10;
    /// Parameter: surface \[m²\].
    pub const AREA: u32 = 11;
    /// Parameter: level of zero storage \[m\].
    pub const H0: u32 = 12;
    /// Parameter: minimum environmental flow [m³/s].
    pub const ENVIRONMENTAL_FLOW: u32 = 13;
    /// Parameter: dry threshold \[m\].
    pub const DRY_LEVEL: u32 = 14;
    /// Parameter: flood threshold \[m\].
    pub const FLOOD_LEVEL: u32 = 15;
    /// Parameter: longest integration sub-step \[s\].
    pub const MAX_SUBSTEP: u32 = 16;
    /// Parameter: rating-curve coefficient C_r.
    pub const RATING_COEFFICIENT: u32 = 17;
    /// Parameter: rating-curve offset α \[m\].
    pub const RATING_OFFSET: u32 = 18;
    /// Parameter: rating-curve exponent β.
    pub const RATING_EXPONENT: u32 = 19;
    /// Parameter: level above which the minimum release is the rating curve \[m\].
    pub const FREE_SPILL_LEVEL: u32 = 20;
    /// Parameter: top of the linear max-release branch \[m\].
    pub const LINEAR_BRANCH_TOP: u32 = 21;
    /// Parameter: slope of the linear branch [m³/s per m].
    pub const LINEAR_BRANCH_SLOPE: u32 = 22;
    /// Parameter: intercept of the linear branch [m³/s].
    pub const LINEAR_BRANCH_INTERCEPT: u32 = 23;
    /// Boolean parameter: ideal actuator.
    pub const IDEAL_ACTUATOR: u32 = 0;
    /// Boolean output: level below the dry threshold.
    pub const BELOW_DRY: u32 = 1;
    /// Boolean output: level above the flood threshold.
    pub const ABOVE_FLOOD: u32 = 2;
    /// Boolean parameter: take the inflow from the table instead of the input.
    pub const INFLOW_FROM_TABLE: u32 = 3;
    /// String parameter: FMI time 0 as an ISO-8601 timestamp.
    pub const START_DATE: u32 = 0;
    /// String parameter: the inflow table's file name in resources/.
    pub const INFLOW_TABLE: u32 = 1;
    /// Parameter: the lowest level simulated \[m\].
    pub const LEVEL_FLOOR: u32 = 24;
}

/// The most integration sub-steps one doStep may take: a step that would need more (a huge
/// step, or a tiny `max_substep`) is refused with a message instead of running for hours. At
/// the smallest `max_substep`, 1 s, it allows steps of 11 days.
pub const MAX_SUBSTEPS_PER_STEP: f64 = 1.0e6;

/// The sub-step count and length of a step of `step_s`, or why the step is refused.
fn substeps(step_s: f64, max_substep_s: f64) -> Result<(usize, f64), String> {
    let count = (step_s / max_substep_s).ceil().max(1.0);
    if !(count <= MAX_SUBSTEPS_PER_STEP) {
        return Err(format!(
            "communicationStepSize {step_s} s needs {count:e} sub-steps of at most max_substep = \
             {max_substep_s} s, more than the {MAX_SUBSTEPS_PER_STEP:e} one step may take"
        ));
    }
    Ok((count as usize, step_s / count))
}

const M3S: Option<&str> = Some("m3/s");
const M: Option<&str> = Some("m");

static VARIABLES: [Variable; 27] = [
    var("release_decision", vr::RELEASE_DECISION, Input, Continuous, Start::Real(0.0), M3S, "Release decision u from the controller"),
    var("inflow", vr::INFLOW, Input, Continuous, Start::Real(0.0), M3S, "Inflow q, used unless inflow_from_table"),
    var("level", vr::LEVEL, Output, Continuous, Start::RealCalculated, M, "Lake level h (Malgrate gauge)"),
    var("storage", vr::STORAGE, Output, Continuous, Start::RealCalculated, Some("m3"), "Storage s = area (h - h0)"),
    var("release", vr::RELEASE, Output, Continuous, Start::RealCalculated, M3S, "Mean actual release over the last step"),
    var("inflow_mean", vr::INFLOW_MEAN, Output, Continuous, Start::RealCalculated, M3S, "Mean inflow over the last step"),
    var("level_start", vr::LEVEL_START, Parameter, Fixed, Start::Real(k::LEVEL_2000_01_01_M), M, "Level at FMI time 0 (observed 2000-01-01); at or above level_floor").bounded(-10.0, 10.0),
    var("area", vr::AREA, Parameter, Fixed, Start::Real(k::LAKE_AREA_M2), Some("m2"), "Lake surface, constant").bounded(1.0, 1e12),
    var("h0", vr::H0, Parameter, Fixed, Start::Real(k::LAKE_H0_M), M, "Level of zero regulated storage (not the bottom of the lake)").bounded(-10.0, 10.0),
    var("environmental_flow", vr::ENVIRONMENTAL_FLOW, Parameter, Fixed, Start::Real(k::ENVIRONMENTAL_FLOW_M3S), M3S, "Minimum environmental flow while h0 < h <= free_spill_level").bounded(0.0, 1e5),
    var("dry_level", vr::DRY_LEVEL, Parameter, Fixed, Start::Real(k::DRY_LEVEL_M), M, "Dry (low-level) threshold for below_dry").bounded(-10.0, 10.0),
    var("flood_level", vr::FLOOD_LEVEL, Parameter, Fixed, Start::Real(k::FLOOD_LEVEL_M), M, "Flood threshold for above_flood").bounded(-10.0, 10.0),
    var("max_substep", vr::MAX_SUBSTEP, Parameter, Fixed, Start::Real(k::CONTROL_STEP_S), Some("s"), "Longest integration sub-step").bounded(1.0, 1e7),
    var("rating_coefficient", vr::RATING_COEFFICIENT, Parameter, Fixed, Start::Real(k::RATING_COEFF_M3S), None, "Rating curve C_r (h - alpha)^beta: C_r [m3/s per m^beta]").bounded(0.0, 1e6),
    var("rating_offset", vr::RATING_OFFSET, Parameter, Fixed, Start::Real(k::RATING_OFFSET_M), M, "Rating curve offset alpha").bounded(-10.0, 10.0),
    var("rating_exponent", vr::RATING_EXPONENT, Parameter, Fixed, Start::Real(k::RATING_EXPONENT), None, "Rating curve exponent beta").bounded(0.0, 10.0),
    var("free_spill_level", vr::FREE_SPILL_LEVEL, Parameter, Fixed, Start::Real(k::FREE_SPILL_LEVEL_M), M, "Above this level the minimum release is the rating curve").bounded(-10.0, 10.0),
    var("linear_branch_top", vr::LINEAR_BRANCH_TOP, Parameter, Fixed, Start::Real(k::LINEAR_BRANCH_TOP_M), M, "Between h0 and this level the maximum release is linear").bounded(-10.0, 10.0),
    var("linear_branch_slope", vr::LINEAR_BRANCH_SLOPE, Parameter, Fixed, Start::Real(k::LINEAR_BRANCH_SLOPE), None, "Slope of the linear maximum-release branch [m3/s per m]").bounded(-1e7, 1e7),
    var("linear_branch_intercept", vr::LINEAR_BRANCH_INTERCEPT, Parameter, Fixed, Start::Real(k::LINEAR_BRANCH_INTERCEPT_M3S), M3S, "Intercept of the linear maximum-release branch").bounded(-1e7, 1e7),
    var("ideal_actuator", vr::IDEAL_ACTUATOR, Parameter, Fixed, Start::Boolean(false), None, "Release exactly u (clipped at 0 and by the water available) instead of the min/max release curves"),
    var("below_dry", vr::BELOW_DRY, Output, Discrete, Start::BooleanCalculated, None, "level < dry_level"),
    var("above_flood", vr::ABOVE_FLOOD, Output, Discrete, Start::BooleanCalculated, None, "level > flood_level"),
    var("inflow_from_table", vr::INFLOW_FROM_TABLE, Parameter, Fixed, Start::Boolean(false), None, "Take the inflow from resources/<inflow_table> instead of the inflow input"),
    var("start_date", vr::START_DATE, Parameter, Fixed, Start::String(k::PAPER_CASE_START), None, "Calendar time of FMI time 0 (ISO 8601)"),
    var("inflow_table", vr::INFLOW_TABLE, Parameter, Fixed, Start::String(resource_files::INFLOW_TABLE), None, "Inflow table in resources/: CSV timestamp,value [m3/s], daily or hourly, held within its step"),
    var("level_floor", vr::LEVEL_FLOOR, Parameter, Fixed, Start::Real(k::LEVEL_FLOOR_M), M, "Lowest level simulated, at or below h0: no release below it (levels below h0 are negative regulated storage)").bounded(-10.0, 10.0),
];

/// The lake: parameters, state and last-step outputs.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Reservoir {
    release_decision_m3s: f64,
    inflow_input_m3s: f64,
    storage_m3: f64,
    release_mean_m3s: f64,
    inflow_mean_m3s: f64,
    level_start_m: f64,
    area_m2: f64,
    h0_m: f64,
    environmental_flow_m3s: f64,
    dry_level_m: f64,
    flood_level_m: f64,
    max_substep_s: f64,
    rating_coefficient: f64,
    rating_offset_m: f64,
    rating_exponent: f64,
    free_spill_level_m: f64,
    linear_branch_top_m: f64,
    linear_branch_slope: f64,
    linear_branch_intercept_m3s: f64,
    level_floor_m: f64,
    ideal_actuator: bool,
    inflow_from_table: bool,
    start_date: String,
    inflow_table: String,
    /// Set at exitInitializationMode.
    start_epoch_s: f64,
    table: Option<StepTable>,
}

impl Reservoir {
    fn level_m(&self) -> f64 {
        self.storage_m3 / self.area_m2 + self.h0_m
    }

    /// The (negative) regulated storage at `level_floor`.
    fn floor_storage_m3(&self) -> f64 {
        self.area_m2 * (self.level_floor_m - self.h0_m)
    }

    fn rating_curve_m3s(&self, level_m: f64) -> f64 {
        self.rating_coefficient
            * (level_m - self.rating_offset_m)
                .max(0.0)
                .powf(self.rating_exponent)
    }

    /// MG `src/lakecomo.cpp` l.44-58.
    pub fn min_release_m3s(&self, level_m: f64) -> f64 {
        if level_m <= self.h0_m {
            0.0
        } else if level_m <= self.free_spill_level_m {
            self.environmental_flow_m3s
        } else {
            self.rating_curve_m3s(level_m)
        }
    }

    /// MG `src/lakecomo.cpp` l.60-73.
    pub fn max_release_m3s(&self, level_m: f64) -> f64 {
        if level_m <= self.h0_m {
            0.0
        } else if level_m <= self.linear_branch_top_m {
            self.linear_branch_slope * level_m + self.linear_branch_intercept_m3s
        } else {
            self.rating_curve_m3s(level_m)
        }
    }

    /// The release over one sub-step of `dt_s` with inflow `inflow_m3s`.
    fn actual_release_m3s(&self, inflow_m3s: f64, dt_s: f64) -> f64 {
        let level = self.level_m();
        let u = self.release_decision_m3s;
        let wanted = if self.ideal_actuator {
            u.max(0.0)
        } else {
            self.max_release_m3s(level)
                .min(self.min_release_m3s(level).max(u))
        };
        let available = ((self.storage_m3 - self.floor_storage_m3()) / dt_s + inflow_m3s).max(0.0);
        wanted.min(available)
    }

    fn inflow_at(&self, time_s: f64) -> Result<f64, String> {
        match &self.table {
            None => Ok(self.inflow_input_m3s),
            Some(table) => table.value_at(self.start_epoch_s + time_s).ok_or_else(|| {
                let (from, to) = table.span_s();
                format!(
                    "the inflow table {:?} covers epoch seconds {from} to {to}; FMI time {time_s} s is outside it",
                    self.inflow_table
                )
            }),
        }
    }

    fn validate(&self) -> Result<(), String> {
        let finite = [
            ("level_start", self.level_start_m),
            ("h0", self.h0_m),
            ("dry_level", self.dry_level_m),
            ("flood_level", self.flood_level_m),
            ("rating_offset", self.rating_offset_m),
            ("free_spill_level", self.free_spill_level_m),
            ("linear_branch_top", self.linear_branch_top_m),
            ("linear_branch_slope", self.linear_branch_slope),
            ("linear_branch_intercept", self.linear_branch_intercept_m3s),
            ("level_floor", self.level_floor_m),
        ];
        for (name, value) in finite {
            if !value.is_finite() {
                return Err(format!("parameter {name} = {value} is not finite"));
            }
        }
        let positive = [("area", self.area_m2), ("max_substep", self.max_substep_s)];
        for (name, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(format!("parameter {name} = {value} must be > 0"));
            }
        }
        let non_negative = [
            ("environmental_flow", self.environmental_flow_m3s),
            ("rating_coefficient", self.rating_coefficient),
            ("rating_exponent", self.rating_exponent),
        ];
        for (name, value) in non_negative {
            if !(value.is_finite() && value >= 0.0) {
                return Err(format!("parameter {name} = {value} must be >= 0"));
            }
        }
        if self.level_floor_m > self.h0_m {
            return Err(format!(
                "parameter level_floor = {} m is above h0 = {} m; it must be at or below it",
                self.level_floor_m, self.h0_m
            ));
        }
        if self.level_start_m < self.level_floor_m {
            return Err(format!(
                "parameter level_start = {} m is below level_floor = {} m, the lowest level \
                 simulated",
                self.level_start_m, self.level_floor_m
            ));
        }
        if self.dry_level_m >= self.flood_level_m {
            return Err(format!(
                "parameter dry_level = {} m must be below flood_level = {} m",
                self.dry_level_m, self.flood_level_m
            ));
        }
        if self.linear_branch_top_m < self.h0_m {
            return Err(format!(
                "parameter linear_branch_top = {} m is below h0",
                self.linear_branch_top_m
            ));
        }
        Ok(())
    }
}

/// A [`Log`] that drops every message, for the plain-Rust use of the model.
struct Silent;

impl Log for Silent {
    fn event(&mut self, _: &str) {}
    fn warning(&mut self, _: &str) {}
}

/// The model's dynamics as plain Rust, without the FMI lifecycle: offline tools (the
/// perfect-foresight bound's replay, the baselines) step the very code the FMU steps.
impl Reservoir {
    /// The FMU with its start values (the Lake Como defaults) at `level_start_m`, the inflow
    /// taken from [`Reservoir::advance`]'s argument, initialized as at exitInitializationMode.
    pub fn lake_como(level_start_m: f64) -> Result<Reservoir, String> {
        let mut lake = Self::instantiate(&Resources::default())?;
        lake.set_real(vr::LEVEL_START, level_start_m);
        lake.initial_outputs(0.0, &Resources::default(), &mut Silent)?;
        Ok(lake)
    }

    /// The level now \[m\].
    pub fn level(&self) -> f64 {
        self.level_m()
    }

    /// One step of `step_s` with the decision and the inflow held, exactly as a doStep of the
    /// FMU (sub-steps of at most `max_substep`, the release re-clipped every sub-step); returns
    /// the mean actual release over the step [m³/s].
    pub fn advance(
        &mut self,
        decision_m3s: f64,
        inflow_m3s: f64,
        step_s: f64,
    ) -> Result<f64, String> {
        if self.table.is_some() {
            return Err("advance takes the inflow as an argument, not from a table".into());
        }
        if !(decision_m3s.is_finite() && inflow_m3s.is_finite() && step_s > 0.0) {
            return Err(format!(
                "advance: decision {decision_m3s}, inflow {inflow_m3s} and step {step_s} s must \
                 be finite, the step > 0"
            ));
        }
        self.release_decision_m3s = decision_m3s;
        self.inflow_input_m3s = inflow_m3s;
        self.do_step(0.0, step_s, &mut Silent)?;
        Ok(self.release_mean_m3s)
    }
}

impl FmuModel for Reservoir {
    const INFO: ModelInfo = ModelInfo {
        model_identifier: "Reservoir",
        description:
            "Lake Como reservoir: mass balance with the Politecnico di Milano release constraints",
        default_step_s: k::CONTROL_STEP_S,
        default_stop_s: k::CONTROL_STEP_S * k::PAPER_CASE_HOURS as f64,
        // Any positive step: the integration sub-steps it at max_substep.
        variable_step: true,
    };

    /// The state changes only inside doStep, so no output has direct feedthrough. At the
    /// start the level and storage come from `level_start` (and the geometry), the inflow from
    /// the input or the table, and nothing has been released yet.
    fn dependencies() -> Vec<Dependencies> {
        let state = ["level_start", "area", "h0"];
        let table = ["inflow", "inflow_from_table", "start_date", "inflow_table"];
        let with = |extra: &'static str| [state.as_slice(), &[extra]].concat();
        [
            ("level", state.to_vec()),
            ("storage", state.to_vec()),
            ("release", Vec::new()),
            ("inflow_mean", table.to_vec()),
            ("below_dry", with("dry_level")),
            ("above_flood", with("flood_level")),
        ]
        .into_iter()
        .map(|(output, initial)| Dependencies {
            output,
            feedthrough: Vec::new(),
            initial,
        })
        .collect()
    }

    fn variables() -> &'static [Variable] {
        &VARIABLES
    }

    fn instantiate(_resources: &Resources) -> Result<Self, String> {
        let mut lake = Reservoir {
            release_decision_m3s: 0.0,
            inflow_input_m3s: 0.0,
            storage_m3: 0.0,
            release_mean_m3s: 0.0,
            inflow_mean_m3s: 0.0,
            level_start_m: k::LEVEL_2000_01_01_M,
            area_m2: k::LAKE_AREA_M2,
            h0_m: k::LAKE_H0_M,
            environmental_flow_m3s: k::ENVIRONMENTAL_FLOW_M3S,
            dry_level_m: k::DRY_LEVEL_M,
            flood_level_m: k::FLOOD_LEVEL_M,
            max_substep_s: k::CONTROL_STEP_S,
            rating_coefficient: k::RATING_COEFF_M3S,
            rating_offset_m: k::RATING_OFFSET_M,
            rating_exponent: k::RATING_EXPONENT,
            free_spill_level_m: k::FREE_SPILL_LEVEL_M,
            linear_branch_top_m: k::LINEAR_BRANCH_TOP_M,
            linear_branch_slope: k::LINEAR_BRANCH_SLOPE,
            linear_branch_intercept_m3s: k::LINEAR_BRANCH_INTERCEPT_M3S,
            level_floor_m: k::LEVEL_FLOOR_M,
            ideal_actuator: false,
            inflow_from_table: false,
            start_date: k::PAPER_CASE_START.to_string(),
            inflow_table: resource_files::INFLOW_TABLE.to_string(),
            start_epoch_s: 0.0,
            table: None,
        };
        lake.storage_m3 = lake.area_m2 * (lake.level_start_m - lake.h0_m);
        Ok(lake)
    }

    fn get_real(&self, vr: u32) -> f64 {
        match vr {
            vr::RELEASE_DECISION => self.release_decision_m3s,
            vr::INFLOW => self.inflow_input_m3s,
            vr::LEVEL => self.level_m(),
            vr::STORAGE => self.storage_m3,
            vr::RELEASE => self.release_mean_m3s,
            vr::INFLOW_MEAN => self.inflow_mean_m3s,
            vr::LEVEL_START => self.level_start_m,
            vr::AREA => self.area_m2,
            vr::H0 => self.h0_m,
            vr::ENVIRONMENTAL_FLOW => self.environmental_flow_m3s,
            vr::DRY_LEVEL => self.dry_level_m,
            vr::FLOOD_LEVEL => self.flood_level_m,
            vr::MAX_SUBSTEP => self.max_substep_s,
            vr::RATING_COEFFICIENT => self.rating_coefficient,
            vr::RATING_OFFSET => self.rating_offset_m,
            vr::RATING_EXPONENT => self.rating_exponent,
            vr::FREE_SPILL_LEVEL => self.free_spill_level_m,
            vr::LINEAR_BRANCH_TOP => self.linear_branch_top_m,
            vr::LINEAR_BRANCH_SLOPE => self.linear_branch_slope,
            vr::LINEAR_BRANCH_INTERCEPT => self.linear_branch_intercept_m3s,
            vr::LEVEL_FLOOR => self.level_floor_m,
            _ => f64::NAN,
        }
    }

    fn set_real(&mut self, vr: u32, value: f64) {
        let slot = match vr {
            vr::RELEASE_DECISION => &mut self.release_decision_m3s,
            vr::INFLOW => &mut self.inflow_input_m3s,
            vr::LEVEL_START => &mut self.level_start_m,
            vr::AREA => &mut self.area_m2,
            vr::H0 => &mut self.h0_m,
            vr::ENVIRONMENTAL_FLOW => &mut self.environmental_flow_m3s,
            vr::DRY_LEVEL => &mut self.dry_level_m,
            vr::FLOOD_LEVEL => &mut self.flood_level_m,
            vr::MAX_SUBSTEP => &mut self.max_substep_s,
            vr::RATING_COEFFICIENT => &mut self.rating_coefficient,
            vr::RATING_OFFSET => &mut self.rating_offset_m,
            vr::RATING_EXPONENT => &mut self.rating_exponent,
            vr::FREE_SPILL_LEVEL => &mut self.free_spill_level_m,
            vr::LINEAR_BRANCH_TOP => &mut self.linear_branch_top_m,
            vr::LINEAR_BRANCH_SLOPE => &mut self.linear_branch_slope,
            vr::LINEAR_BRANCH_INTERCEPT => &mut self.linear_branch_intercept_m3s,
            vr::LEVEL_FLOOR => &mut self.level_floor_m,
            _ => return,
        };
        *slot = value;
        if matches!(vr, vr::LEVEL_START | vr::AREA | vr::H0) {
            // Before initialization the state follows its parameters.
            self.storage_m3 = self.area_m2 * (self.level_start_m - self.h0_m);
        }
    }

    fn get_boolean(&self, vr: u32) -> bool {
        match vr {
            vr::IDEAL_ACTUATOR => self.ideal_actuator,
            vr::BELOW_DRY => self.level_m() < self.dry_level_m,
            vr::ABOVE_FLOOD => self.level_m() > self.flood_level_m,
            vr::INFLOW_FROM_TABLE => self.inflow_from_table,
            _ => false,
        }
    }

    fn set_boolean(&mut self, vr: u32, value: bool) {
        match vr {
            vr::IDEAL_ACTUATOR => self.ideal_actuator = value,
            vr::INFLOW_FROM_TABLE => self.inflow_from_table = value,
            _ => {}
        }
    }

    fn get_string(&self, vr: u32) -> String {
        match vr {
            vr::START_DATE => self.start_date.clone(),
            vr::INFLOW_TABLE => self.inflow_table.clone(),
            _ => String::new(),
        }
    }

    fn set_string(&mut self, vr: u32, value: &str) {
        match vr {
            vr::START_DATE => self.start_date = value.to_string(),
            vr::INFLOW_TABLE => self.inflow_table = value.to_string(),
            _ => {}
        }
    }

    /// The state at the start from `level_start`, and the inflow there (the input, or the
    /// table at `start_time_s`); no water has been released yet.
    fn initial_outputs(
        &mut self,
        start_time_s: f64,
        resources: &Resources,
        log: &mut dyn Log,
    ) -> Result<(), String> {
        self.validate()?;
        let start =
            parse_timestamp(&self.start_date).map_err(|e| format!("parameter start_date: {e}"))?;
        self.start_epoch_s = epoch_seconds(start);
        self.table = None;
        if self.inflow_from_table {
            let (path, text) = resources.read_text("inflow_table", &self.inflow_table)?;
            let table = StepTable::parse_csv(&text, &path)
                .map_err(|e| format!("parameter inflow_table: {e}"))?;
            if table.value_at(self.start_epoch_s).is_none() {
                return Err(format!(
                    "inflow table {} does not cover start_date {}",
                    path.display(),
                    self.start_date
                ));
            }
            log.event(&format!(
                "inflow from {} ({} rows)",
                path.display(),
                table.values.len()
            ));
            self.table = Some(table);
        }
        self.storage_m3 = self.area_m2 * (self.level_start_m - self.h0_m);
        self.release_mean_m3s = 0.0;
        // The inflow of the step that ended at the start: the input, or the table just before
        // the start (at the start where the table begins there), as a controller reading
        // inflow_mean at the start expects.
        self.inflow_mean_m3s = match &self.table {
            Some(table) => match table.value_at(self.start_epoch_s + start_time_s - 1.0) {
                Some(value) => value,
                None => self.inflow_at(start_time_s)?,
            },
            None => self.inflow_at(start_time_s)?,
        };
        Ok(())
    }

    fn do_step(
        &mut self,
        time_s: f64,
        step_s: f64,
        _log: &mut dyn Log,
    ) -> Result<StepOutcome, String> {
        let (substeps, dt_s) = substeps(step_s, self.max_substep_s)?;
        let (mut released_m3, mut inflowed_m3) = (0.0, 0.0);
        for i in 0..substeps {
            let inflow = self.inflow_at(time_s + i as f64 * dt_s)?;
            let release = self.actual_release_m3s(inflow, dt_s);
            // Negative inflow (net evaporation) can only empty the lake down to the floor.
            self.storage_m3 =
                (self.storage_m3 + dt_s * (inflow - release)).max(self.floor_storage_m3());
            released_m3 += release * dt_s;
            inflowed_m3 += inflow * dt_s;
        }
        self.release_mean_m3s = released_m3 / step_s;
        self.inflow_mean_m3s = inflowed_m3 / step_s;
        Ok(StepOutcome::Ok)
    }

    fn check_restored(&self) -> Result<(), String> {
        self.validate()?;
        let state = [
            ("release_decision", self.release_decision_m3s),
            ("inflow", self.inflow_input_m3s),
            ("storage", self.storage_m3),
            ("release", self.release_mean_m3s),
            ("inflow_mean", self.inflow_mean_m3s),
            ("the start epoch", self.start_epoch_s),
        ];
        for (name, value) in state {
            if !value.is_finite() {
                return Err(format!("{name} = {value} is not finite"));
            }
        }
        if self.storage_m3 < self.floor_storage_m3() {
            return Err(format!(
                "storage = {} m3 is below the storage at level_floor, {} m3",
                self.storage_m3,
                self.floor_storage_m3()
            ));
        }
        if let Some(table) = &self.table {
            table
                .check()
                .map_err(|why| format!("its inflow table is invalid: {why}"))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Quiet;
    impl Log for Quiet {
        fn event(&mut self, _: &str) {}
        fn warning(&mut self, _: &str) {}
    }

    fn lake() -> Reservoir {
        let mut lake = Reservoir::instantiate(&Resources::default()).unwrap();
        lake.initial_outputs(0.0, &Resources::default(), &mut Quiet)
            .unwrap();
        lake
    }

    #[test]
    fn release_curves_match_the_polimi_values() {
        let lake = lake();
        // lake-como-model.md §3.3: the curve is continuous at -0.4 m (148.81) and gives
        // 491.609 at 1.3 m and 478.662 at 1.25 m.
        assert!((lake.max_release_m3s(-0.4) - 148.81).abs() < 0.01);
        assert!((lake.rating_curve_m3s(-0.4) - 148.809).abs() < 0.01);
        assert!((lake.max_release_m3s(1.3) - 491.609).abs() < 0.01);
        assert!((lake.min_release_m3s(1.3) - 491.609).abs() < 0.01);
        assert_eq!(lake.min_release_m3s(1.25), 5.0);
        assert_eq!(lake.min_release_m3s(-0.5), 0.0);
        assert_eq!(lake.max_release_m3s(-0.5), 0.0);
    }

    #[test]
    fn a_day_step_is_24_hourly_substeps_and_closes_the_mass_balance() {
        let mut lake = lake();
        lake.inflow_input_m3s = 100.0;
        lake.release_decision_m3s = 40.0;
        let before = lake.storage_m3;
        lake.do_step(0.0, 86_400.0, &mut Quiet).unwrap();
        assert_eq!(lake.release_mean_m3s, 40.0);
        assert!((lake.storage_m3 - before - 86_400.0 * 60.0).abs() < 1e-3);
    }

    #[test]
    fn the_ideal_actuator_cannot_release_water_below_the_floor() {
        let mut lake = lake();
        lake.ideal_actuator = true;
        let floor = lake.floor_storage_m3();
        lake.storage_m3 = floor + 1e6;
        lake.inflow_input_m3s = 0.0;
        lake.release_decision_m3s = 1000.0;
        lake.do_step(0.0, 3600.0, &mut Quiet).unwrap();
        assert_eq!(lake.storage_m3, floor);
        assert!((lake.level_m() - k::LEVEL_FLOOR_M).abs() < 1e-12);
        assert!((lake.release_mean_m3s - 1e6 / 3600.0).abs() < 1e-6);
    }

    #[test]
    fn below_h0_the_curves_release_nothing_and_the_ideal_actuator_what_it_is_told() {
        // 1984-02-13, the record's minimum: -0.705 m, negative regulated storage.
        let mut lake = Reservoir::instantiate(&Resources::default()).unwrap();
        lake.level_start_m = -0.705;
        lake.initial_outputs(0.0, &Resources::default(), &mut Quiet)
            .unwrap();
        assert!(lake.storage_m3 < 0.0);
        lake.inflow_input_m3s = 20.0;
        lake.release_decision_m3s = 100.0;
        let before = lake.storage_m3;
        lake.do_step(0.0, 3600.0, &mut Quiet).unwrap();
        assert_eq!(
            lake.release_mean_m3s, 0.0,
            "no release below h0 on the curves"
        );
        assert!((lake.storage_m3 - before - 3600.0 * 20.0).abs() < 1e-6);
        lake.ideal_actuator = true;
        let before = lake.storage_m3;
        lake.do_step(3600.0, 3600.0, &mut Quiet).unwrap();
        assert_eq!(lake.release_mean_m3s, 100.0);
        assert!((lake.storage_m3 - before + 3600.0 * 80.0).abs() < 1e-6);
    }

    #[test]
    fn a_step_needing_too_many_substeps_is_refused_at_once() {
        let mut lake = lake();
        let started = std::time::Instant::now();
        let err = lake.do_step(0.0, 1e300, &mut Quiet).unwrap_err();
        assert!(
            err.contains("sub-steps") && err.contains("max_substep"),
            "{err}"
        );
        lake.max_substep_s = 1.0;
        assert!(lake.do_step(0.0, 2e6, &mut Quiet).is_err());
        assert!(lake.do_step(0.0, 86_400.0, &mut Quiet).is_ok());
        assert!(started.elapsed().as_secs_f64() < 5.0);
    }

    #[test]
    fn a_restored_state_is_checked() {
        let mut lake = lake();
        assert!(lake.check_restored().is_ok());
        lake.storage_m3 = f64::NAN;
        assert!(lake.check_restored().unwrap_err().contains("storage"));
        let mut lake = self::lake();
        lake.storage_m3 = lake.floor_storage_m3() - 1.0;
        assert!(lake.check_restored().unwrap_err().contains("level_floor"));
        let mut lake = self::lake();
        lake.dry_level_m = 2.0;
        assert!(lake.check_restored().unwrap_err().contains("dry_level"));
    }

    #[test]
    fn the_curves_enforce_the_environmental_flow() {
        let mut lake = lake();
        lake.inflow_input_m3s = 50.0;
        lake.release_decision_m3s = 0.0;
        lake.do_step(0.0, 3600.0, &mut Quiet).unwrap();
        assert_eq!(lake.release_mean_m3s, 5.0);
    }

    #[test]
    fn bad_parameters_are_named() {
        let mut lake = Reservoir::instantiate(&Resources::default()).unwrap();
        lake.area_m2 = 0.0;
        let err = lake
            .initial_outputs(0.0, &Resources::default(), &mut Quiet)
            .unwrap_err();
        assert!(err.contains("area"), "{err}");
        let mut lake = Reservoir::instantiate(&Resources::default()).unwrap();
        lake.level_start_m = -1.1;
        let err = lake
            .initial_outputs(0.0, &Resources::default(), &mut Quiet)
            .unwrap_err();
        assert!(
            err.contains("level_start") && err.contains("level_floor"),
            "{err}"
        );
        let mut lake = Reservoir::instantiate(&Resources::default()).unwrap();
        lake.level_floor_m = -0.4;
        let err = lake
            .initial_outputs(0.0, &Resources::default(), &mut Quiet)
            .unwrap_err();
        assert!(err.contains("level_floor") && err.contains("h0"), "{err}");
        let mut lake = Reservoir::instantiate(&Resources::default()).unwrap();
        lake.start_date = "tomorrow".into();
        let err = lake
            .initial_outputs(0.0, &Resources::default(), &mut Quiet)
            .unwrap_err();
        assert!(err.contains("start_date"), "{err}");
        let mut lake = Reservoir::instantiate(&Resources::default()).unwrap();
        lake.inflow_from_table = true;
        let err = lake
            .initial_outputs(0.0, &Resources::default(), &mut Quiet)
            .unwrap_err();
        assert!(err.contains("inflow.csv"), "{err}");
    }
}
