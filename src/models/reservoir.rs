//! The Reservoir FMU: Lake Como's mass balance with the Politecnico di Milano simulator's
//! release constraints. Its parameters are one line each in the settings table below
//! ([`crate::settings!`], as the ScenarioMPC's); every default comes from
//! [`crate::constants`], which cites `../shared/docs/lake-como-model.md`.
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
use crate::fmi::model::{
    var, Causality::*, Dependencies, FmuModel, Log, ModelInfo, Resources, Start, StepOutcome,
    Variability::*, Variable,
};
use crate::time::{epoch_seconds, parse_timestamp};

const M3S: Option<&str> = Some("m3/s");
const M: Option<&str> = Some("m");
const M2: Option<&str> = Some("m2");
const S: Option<&str> = Some("s");

crate::settings! {
    /// The Reservoir's parameters as the importer set them (checked when Initialization Mode
    /// ends).
    pub struct Parameters;
    /// Value references of the parameters.
    pub mod pvr;
    /// The Reservoir's initial unknowns by what they are computed from (see
    /// [`Reservoir::dependencies`]).
    pub enum InitialGroup {
        /// The start state, `level` and `storage` (and the two flags, which compare the level).
        State,
        /// `below_dry`, beyond the state.
        Dry,
        /// `above_flood`, beyond the state.
        Flood,
        /// `inflow_mean` at the start: the input or the inflow table.
        Inflow,
    }
    // name (CONST = vr): kind = start, bounds, unit, variability, structural?, feeds, "description";
    level_start (LEVEL_START = 10): Real = k::LEVEL_2000_01_01_M, [-10, 10], M, Fixed, plain, [State], "Level at FMI time 0 (observed 2000-01-01); at or above level_floor";
    area (AREA = 11): Real = k::LAKE_AREA_M2, [1, 1e12], M2, Fixed, plain, [State], "Lake surface, constant";
    h0 (H0 = 12): Real = k::LAKE_H0_M, [-10, 10], M, Fixed, plain, [State], "Level of zero regulated storage (not the bottom of the lake)";
    environmental_flow (ENVIRONMENTAL_FLOW = 13): Real = k::ENVIRONMENTAL_FLOW_M3S, [0, 1e5], M3S, Fixed, plain, [], "Minimum environmental flow while h0 < h <= free_spill_level";
    dry_level (DRY_LEVEL = 14): Real = k::DRY_LEVEL_M, [-10, 10], M, Fixed, plain, [Dry], "Dry (low-level) threshold for below_dry";
    flood_level (FLOOD_LEVEL = 15): Real = k::FLOOD_LEVEL_M, [-10, 10], M, Fixed, plain, [Flood], "Flood threshold for above_flood";
    max_substep (MAX_SUBSTEP = 16): Real = k::CONTROL_STEP_S, [1, 1e7], S, Fixed, plain, [], "Longest integration sub-step";
    rating_coefficient (RATING_COEFFICIENT = 17): Real = k::RATING_COEFF_M3S, [0, 1e6], None, Fixed, plain, [], "Rating curve C_r (h - alpha)^beta: C_r [m3/s per m^beta]";
    rating_offset (RATING_OFFSET = 18): Real = k::RATING_OFFSET_M, [-10, 10], M, Fixed, plain, [], "Rating curve offset alpha";
    rating_exponent (RATING_EXPONENT = 19): Real = k::RATING_EXPONENT, [0, 10], None, Fixed, plain, [], "Rating curve exponent beta";
    free_spill_level (FREE_SPILL_LEVEL = 20): Real = k::FREE_SPILL_LEVEL_M, [-10, 10], M, Fixed, plain, [], "Above this level the minimum release is the rating curve";
    linear_branch_top (LINEAR_BRANCH_TOP = 21): Real = k::LINEAR_BRANCH_TOP_M, [-10, 10], M, Fixed, plain, [], "Between h0 and this level the maximum release is linear";
    linear_branch_slope (LINEAR_BRANCH_SLOPE = 22): Real = k::LINEAR_BRANCH_SLOPE, [-1e7, 1e7], None, Fixed, plain, [], "Slope of the linear maximum-release branch [m3/s per m]";
    linear_branch_intercept (LINEAR_BRANCH_INTERCEPT = 23): Real = k::LINEAR_BRANCH_INTERCEPT_M3S, [-1e7, 1e7], M3S, Fixed, plain, [], "Intercept of the linear maximum-release branch";
    ideal_actuator (IDEAL_ACTUATOR = 0): Boolean = false, -, None, Fixed, plain, [], "Release exactly u (clipped at 0 and by the water available) instead of the min/max release curves";
    inflow_from_table (INFLOW_FROM_TABLE = 3): Boolean = true, -, None, Fixed, plain, [Inflow], "Take the inflow from resources/<inflow_table> (the paper's record); false to drive it from the inflow input";
    start_date (START_DATE = 0): String = k::PAPER_CASE_START, -, None, Fixed, plain, [Inflow], "Calendar time of FMI time 0 (ISO 8601)";
    inflow_table (INFLOW_TABLE = 1): String = resource_files::INFLOW_TABLE, -, None, Fixed, plain, [Inflow], "Inflow table in resources/: CSV timestamp,value [m3/s], daily or hourly, held within its step";
    level_floor (LEVEL_FLOOR = 24): Real = k::LEVEL_FLOOR_M, [-10, 10], M, Fixed, plain, [], "Lowest level simulated, at or below h0: no release below it (levels below h0 are negative regulated storage)";
}

/// Value references of the inputs and outputs (Real unless noted), and of the parameters
/// ([`pvr`]).
pub mod vr {
    pub use super::pvr::*;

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
    /// Boolean output: level below the dry threshold.
    pub const BELOW_DRY: u32 = 1;
    /// Boolean output: level above the flood threshold.
    pub const ABOVE_FLOOD: u32 = 2;
}

/// The most integration sub-steps one doStep may take: a step that would need more (a huge
/// step, or a tiny `max_substep`) is refused with a message instead of running for hours. At
/// the smallest `max_substep`, 1 s, it allows steps of 11 days.
pub const MAX_SUBSTEPS_PER_STEP: f64 = 1.0e6;

/// The sub-step count and length of a step of `step_s`, or why the step is refused.
fn substeps(step_s: f64, max_substep_s: f64) -> Result<(usize, f64), String> {
    let count = (step_s / max_substep_s).ceil().max(1.0);
    // A NaN count is refused too (the FMI layer already refuses a NaN step).
    if count.is_nan() || count > MAX_SUBSTEPS_PER_STEP {
        return Err(format!(
            "communicationStepSize {step_s} s needs {count:e} sub-steps of at most max_substep = \
             {max_substep_s} s, more than the {MAX_SUBSTEPS_PER_STEP:e} one step may take"
        ));
    }
    Ok((count as usize, step_s / count))
}

#[rustfmt::skip]
static INPUTS_AND_OUTPUTS: [Variable; 8] = [
    var("release_decision", vr::RELEASE_DECISION, Input, Continuous, Start::Real(0.0), M3S, "Release decision u from the controller"),
    var("inflow", vr::INFLOW, Input, Continuous, Start::Real(0.0), M3S, "Inflow q, used when inflow_from_table = false").bounded(0.0, k::FLOW_MAX_M3S),
    var("level", vr::LEVEL, Output, Continuous, Start::RealCalculated, M, "Lake level h (Malgrate gauge)"),
    var("storage", vr::STORAGE, Output, Continuous, Start::RealCalculated, Some("m3"), "Storage s = area (h - h0)"),
    var("release", vr::RELEASE, Output, Continuous, Start::RealCalculated, M3S, "Mean actual release over the last step"),
    var("inflow_mean", vr::INFLOW_MEAN, Output, Continuous, Start::RealCalculated, M3S, "Mean inflow over the last step"),
    var("below_dry", vr::BELOW_DRY, Output, Discrete, Start::BooleanCalculated, None, "level < dry_level"),
    var("above_flood", vr::ABOVE_FLOOD, Output, Discrete, Start::BooleanCalculated, None, "level > flood_level"),
];

/// The variable table: the inputs and outputs, then the settings.
fn variable_table() -> &'static [Variable] {
    static TABLE: std::sync::OnceLock<Vec<Variable>> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        let mut table = INPUTS_AND_OUTPUTS.to_vec();
        table.extend(Parameters::rows());
        table
    })
}

/// The lake: parameters, state and last-step outputs.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Reservoir {
    p: Parameters,
    release_decision_m3s: f64,
    inflow_input_m3s: f64,
    storage_m3: f64,
    release_mean_m3s: f64,
    inflow_mean_m3s: f64,
    /// Set at exitInitializationMode.
    start_epoch_s: f64,
    table: Option<StepTable>,
    /// Whether the warning that the `inflow` input is ignored (the table gives the inflow)
    /// was logged; once per initialization, not part of the FMU state.
    #[serde(skip)]
    ignored_inflow_warned: bool,
}

impl Reservoir {
    fn level_m(&self) -> f64 {
        self.storage_m3 / self.p.area + self.p.h0
    }

    /// The storage at `level_start`, the state before the first step.
    fn start_storage_m3(&self) -> f64 {
        self.p.area * (self.p.level_start - self.p.h0)
    }

    /// The (negative) regulated storage at `level_floor`.
    fn floor_storage_m3(&self) -> f64 {
        self.p.area * (self.p.level_floor - self.p.h0)
    }

    fn rating_curve_m3s(&self, level_m: f64) -> f64 {
        self.p.rating_coefficient
            * (level_m - self.p.rating_offset)
                .max(0.0)
                .powf(self.p.rating_exponent)
    }

    /// MG `src/lakecomo.cpp` l.44-58.
    pub fn min_release_m3s(&self, level_m: f64) -> f64 {
        if level_m <= self.p.h0 {
            0.0
        } else if level_m <= self.p.free_spill_level {
            self.p.environmental_flow
        } else {
            self.rating_curve_m3s(level_m)
        }
    }

    /// MG `src/lakecomo.cpp` l.60-73.
    pub fn max_release_m3s(&self, level_m: f64) -> f64 {
        if level_m <= self.p.h0 {
            0.0
        } else if level_m <= self.p.linear_branch_top {
            self.p.linear_branch_slope * level_m + self.p.linear_branch_intercept
        } else {
            self.rating_curve_m3s(level_m)
        }
    }

    /// The release over one sub-step of `dt_s` with inflow `inflow_m3s`.
    fn actual_release_m3s(&self, inflow_m3s: f64, dt_s: f64) -> f64 {
        let level = self.level_m();
        let u = self.release_decision_m3s;
        let wanted = if self.p.ideal_actuator {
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
                    self.p.inflow_table
                )
            }),
        }
    }

    /// The declared ranges of the parameters ([`Parameters::check_ranges`]: finite, and
    /// `area` and `max_substep` positive), then the rules between them.
    fn validate(&self) -> Result<(), String> {
        let p = &self.p;
        p.check_ranges()?;
        if p.level_floor > p.h0 {
            return Err(format!(
                "parameter level_floor = {} m is above h0 = {} m; it must be at or below it",
                p.level_floor, p.h0
            ));
        }
        if p.level_start < p.level_floor {
            return Err(format!(
                "parameter level_start = {} m is below level_floor = {} m, the lowest level \
                 simulated",
                p.level_start, p.level_floor
            ));
        }
        if p.dry_level >= p.flood_level {
            return Err(format!(
                "parameter dry_level = {} m must be below flood_level = {} m",
                p.dry_level, p.flood_level
            ));
        }
        if p.linear_branch_top < p.h0 {
            return Err(format!(
                "parameter linear_branch_top = {} m is below h0",
                p.linear_branch_top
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
    /// taken from [`Reservoir::advance`]'s argument (`inflow_from_table = false`), initialized
    /// as at exitInitializationMode.
    pub fn lake_como(level_start_m: f64) -> Result<Reservoir, String> {
        let mut lake = Self::instantiate(&Resources::default())?;
        lake.set_real(vr::LEVEL_START, level_start_m);
        lake.set_boolean(vr::INFLOW_FROM_TABLE, false);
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
        fmi2_variant: None,
    };

    /// The state changes only inside doStep, so no output has direct feedthrough. At the
    /// start the level and storage come from the settings of [`InitialGroup::State`]
    /// (`level_start` and the geometry), the flags from those and their threshold, the inflow
    /// from the `inflow` input or the settings of [`InitialGroup::Inflow`] (the table), and
    /// nothing has been released yet.
    fn dependencies() -> Vec<Dependencies> {
        use InitialGroup::*;
        let fed = |groups: &[InitialGroup]| -> Vec<&'static str> {
            groups
                .iter()
                .flat_map(|&g| Parameters::feeding(g))
                .collect()
        };
        [
            ("level", fed(&[State])),
            ("storage", fed(&[State])),
            ("release", Vec::new()),
            ("inflow_mean", [vec!["inflow"], fed(&[Inflow])].concat()),
            ("below_dry", fed(&[State, Dry])),
            ("above_flood", fed(&[State, Flood])),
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
        variable_table()
    }

    fn instantiate(_resources: &Resources) -> Result<Self, String> {
        let mut lake = Reservoir {
            p: Parameters::default(),
            release_decision_m3s: 0.0,
            inflow_input_m3s: 0.0,
            storage_m3: 0.0,
            release_mean_m3s: 0.0,
            inflow_mean_m3s: 0.0,
            start_epoch_s: 0.0,
            table: None,
            ignored_inflow_warned: false,
        };
        lake.storage_m3 = lake.start_storage_m3();
        Ok(lake)
    }

    fn get_real(&self, vr: u32) -> f64 {
        if let Some(value) = self.p.get_real(vr) {
            return value;
        }
        match vr {
            vr::RELEASE_DECISION => self.release_decision_m3s,
            vr::INFLOW => self.inflow_input_m3s,
            vr::LEVEL => self.level_m(),
            vr::STORAGE => self.storage_m3,
            vr::RELEASE => self.release_mean_m3s,
            vr::INFLOW_MEAN => self.inflow_mean_m3s,
            _ => f64::NAN,
        }
    }

    fn set_real(&mut self, vr: u32, value: f64) {
        if self.p.set_real(vr, value) {
            if matches!(vr, vr::LEVEL_START | vr::AREA | vr::H0) {
                // Before initialization the state follows its parameters.
                self.storage_m3 = self.start_storage_m3();
            }
            return;
        }
        match vr {
            vr::RELEASE_DECISION => self.release_decision_m3s = value,
            vr::INFLOW => self.inflow_input_m3s = value,
            _ => {}
        }
    }

    fn get_boolean(&self, vr: u32) -> bool {
        if let Some(value) = self.p.get_boolean(vr) {
            return value;
        }
        match vr {
            vr::BELOW_DRY => self.level_m() < self.p.dry_level,
            vr::ABOVE_FLOOD => self.level_m() > self.p.flood_level,
            _ => false,
        }
    }

    fn set_boolean(&mut self, vr: u32, value: bool) {
        self.p.set_boolean(vr, value);
    }

    fn get_string(&self, vr: u32) -> String {
        self.p.get_string(vr).unwrap_or_default()
    }

    fn set_string(&mut self, vr: u32, value: &str) {
        self.p.set_string(vr, value);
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
        let start = parse_timestamp(&self.p.start_date)
            .map_err(|e| format!("parameter start_date: {e}"))?;
        self.start_epoch_s = epoch_seconds(start);
        self.table = None;
        self.ignored_inflow_warned = false;
        if self.p.inflow_from_table {
            let (path, text) = resources.read_text("inflow_table", &self.p.inflow_table)?;
            let table = StepTable::parse_csv(&text, &path)
                .map_err(|e| format!("parameter inflow_table: {e}"))?;
            super::check_flows("inflow_table", &path, &table.values)?;
            if table.value_at(self.start_epoch_s).is_none() {
                return Err(format!(
                    "inflow table {} does not cover start_date {}",
                    path.display(),
                    self.p.start_date
                ));
            }
            log.event(&format!(
                "inflow from {} ({} rows)",
                path.display(),
                table.values.len()
            ));
            self.table = Some(table);
        }
        self.storage_m3 = self.start_storage_m3();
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
        log: &mut dyn Log,
    ) -> Result<StepOutcome, String> {
        let (substeps, dt_s) = substeps(step_s, self.p.max_substep)?;
        // An importer that drives the `inflow` input while the table gives the inflow (the
        // default) is told once, instead of having its input dropped without a word.
        if self.table.is_some() && self.inflow_input_m3s != 0.0 && !self.ignored_inflow_warned {
            log.warning(&format!(
                "the inflow input ({} m3/s) is not used: inflow_from_table = true takes the \
                 inflow from {}; set inflow_from_table = false to drive it from the input",
                self.inflow_input_m3s, self.p.inflow_table
            ));
            self.ignored_inflow_warned = true;
        }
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
    use crate::models::settings_checks;

    #[test]
    fn every_setting_round_trips_through_get_and_set_by_its_value_reference() {
        let rows = Parameters::rows();
        assert_eq!(rows.len(), 19);
        settings_checks::every_setting_round_trips::<Reservoir>(&rows);
    }

    #[test]
    fn every_setting_appears_in_both_xmls_with_its_bounds() {
        let entry = crate::models::by_identifier("Reservoir").unwrap();
        settings_checks::every_setting_appears_in_both_xmls(entry, &Parameters::rows());
    }

    #[test]
    fn the_initial_unknowns_depend_on_the_settings_of_their_groups() {
        let declared = Reservoir::dependencies();
        let of = |name: &str| &declared.iter().find(|d| d.output == name).unwrap().initial;
        assert_eq!(of("level"), &["level_start", "area", "h0"]);
        assert_eq!(of("storage"), of("level"));
        assert!(of("release").is_empty());
        assert_eq!(
            of("inflow_mean"),
            &["inflow", "inflow_from_table", "start_date", "inflow_table"]
        );
        assert_eq!(of("below_dry"), &["level_start", "area", "h0", "dry_level"]);
        assert_eq!(
            of("above_flood"),
            &["level_start", "area", "h0", "flood_level"]
        );
    }

    #[test]
    fn setting_the_start_level_or_the_geometry_moves_the_start_state() {
        let mut lake = Reservoir::instantiate(&Resources::default()).unwrap();
        lake.set_real(vr::LEVEL_START, 0.5);
        assert_eq!(lake.storage_m3, k::LAKE_AREA_M2 * (0.5 - k::LAKE_H0_M));
        lake.set_real(vr::AREA, 1e8);
        assert_eq!(lake.get_real(vr::STORAGE), 1e8 * (0.5 - k::LAKE_H0_M));
        assert!((lake.get_real(vr::LEVEL) - 0.5).abs() < 1e-12);
    }

    struct Quiet;
    impl Log for Quiet {
        fn event(&mut self, _: &str) {}
        fn warning(&mut self, _: &str) {}
    }

    /// The defaults with the inflow from the input (no table in these resources).
    fn lake() -> Reservoir {
        let mut lake = Reservoir::instantiate(&Resources::default()).unwrap();
        lake.p.inflow_from_table = false;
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
        lake.p.ideal_actuator = true;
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
        lake.p.inflow_from_table = false;
        lake.p.level_start = -0.705;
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
        lake.p.ideal_actuator = true;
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
        lake.p.max_substep = 1.0;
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
        lake.p.dry_level = 2.0;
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
        lake.p.area = 0.0;
        let err = lake
            .initial_outputs(0.0, &Resources::default(), &mut Quiet)
            .unwrap_err();
        assert!(err.contains("area"), "{err}");
        let mut lake = Reservoir::instantiate(&Resources::default()).unwrap();
        lake.p.level_start = -1.1;
        let err = lake
            .initial_outputs(0.0, &Resources::default(), &mut Quiet)
            .unwrap_err();
        assert!(
            err.contains("level_start") && err.contains("level_floor"),
            "{err}"
        );
        let mut lake = Reservoir::instantiate(&Resources::default()).unwrap();
        lake.p.level_floor = -0.4;
        let err = lake
            .initial_outputs(0.0, &Resources::default(), &mut Quiet)
            .unwrap_err();
        assert!(err.contains("level_floor") && err.contains("h0"), "{err}");
        let mut lake = Reservoir::instantiate(&Resources::default()).unwrap();
        lake.p.start_date = "tomorrow".into();
        let err = lake
            .initial_outputs(0.0, &Resources::default(), &mut Quiet)
            .unwrap_err();
        assert!(err.contains("start_date"), "{err}");
        // By default the inflow comes from the table, which these resources do not hold.
        let lake = Reservoir::instantiate(&Resources::default()).unwrap();
        assert!(lake.p.inflow_from_table);
        let mut lake = lake;
        let err = lake
            .initial_outputs(0.0, &Resources::default(), &mut Quiet)
            .unwrap_err();
        assert!(err.contains("inflow.csv"), "{err}");
    }

    /// Keeps the warnings.
    #[derive(Default)]
    struct Warnings(Vec<String>);
    impl Log for Warnings {
        fn event(&mut self, _: &str) {}
        fn warning(&mut self, message: &str) {
            self.0.push(message.to_string());
        }
    }

    #[test]
    fn an_inflow_input_beside_the_table_is_warned_about_once_and_the_table_is_used() {
        let dir =
            std::env::temp_dir().join(format!("lario-reservoir-table-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(
            dir.join(resource_files::INFLOW_TABLE),
            "timestamp,value\n2000-01-01,40.0\n2000-01-02,60.0\n",
        )
        .unwrap();
        let resources = Resources {
            dir: Some(dir.clone()),
        };
        let mut lake = Reservoir::instantiate(&resources).unwrap();
        let mut log = Warnings::default();
        lake.initial_outputs(0.0, &resources, &mut log).unwrap();
        // The input at its start value says nothing.
        lake.do_step(0.0, 3600.0, &mut log).unwrap();
        assert!(log.0.is_empty(), "{:?}", log.0);
        assert_eq!(lake.inflow_mean_m3s, 40.0);
        lake.set_real(vr::INFLOW, 500.0);
        for k in 1..4 {
            lake.do_step(k as f64 * 3600.0, 3600.0, &mut log).unwrap();
            assert_eq!(lake.inflow_mean_m3s, 40.0, "the table, not the input");
        }
        assert_eq!(log.0.len(), 1, "{:?}", log.0);
        assert!(
            log.0[0].contains("500") && log.0[0].contains("inflow_from_table = false"),
            "{}",
            log.0[0]
        );
        // A new initialization warns again.
        lake.initial_outputs(0.0, &resources, &mut log).unwrap();
        lake.do_step(0.0, 3600.0, &mut log).unwrap();
        assert_eq!(log.0.len(), 2);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
