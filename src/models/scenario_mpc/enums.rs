//! The ScenarioMPC's FMI Enumerations: each Rust enum the FMU exposes, with the items' codes
//! (the stable numbers of the interface) and names (the enum's own names, so the FMU, the CLIs
//! and the reports say the same word). The one rule for enums in lario's FMUs: every enum is an
//! FMI Enumeration type (FMI 2.0 `SimpleType`, FMI 3.0 `EnumerationType`) whose items these
//! declarations generate; the README says why.

use serde::{Deserialize, Serialize};

use crate::controller::{DemandSource, Objective, ScenarioModel, Strategy};
use crate::fmu_enum;
use crate::mpc::{CostForm, DryConstraint, PlanStatus, ScenarioBound, DEFAULT_SOLVER};

fmu_enum! {
    Strategy, "Strategy", "Where a step's inflow over the horizon comes from" {
        Strategy::Scenario = 0, Strategy::Scenario.name(), "K scenarios sampled from the scenario model (the paper's scenario MPC)";
        Strategy::DeterministicClimatology = 1, Strategy::DeterministicClimatology.name(), "One path: the daily climatology";
        Strategy::DeterministicForecast = 2, Strategy::DeterministicForecast.name(), "One path: the scenario model's nominal forecast";
        Strategy::External = 3, Strategy::External.name(), "One path given by the master in forecast[1..H] (the oracle when it is the true future)";
        Strategy::Ensemble = 4, Strategy::Ensemble.name(), "The master's weighted ensemble in ensemble[1..M,1..H], optionally augmented";
        Strategy::Sop = 5, Strategy::Sop.name(), "No forecast: the standard operating policy (the demand while the level stays sop_margin above dry_level, within the release curves)";
    }
}

fmu_enum! {
    Objective, "Objective", "What a step's plan minimises" {
        Objective::Paper = 0, Objective::Paper.name(), "The paper's eq. (MPC) over the hourly horizon";
        Objective::Operating = 1, Objective::Operating.name(), "The lake's operating objectives over the hourly horizon and horizon_days daily steps";
    }
}

fmu_enum! {
    ScenarioBound, "ScenarioBound", "How K follows from epsilon and beta when scenario_count = 0" {
        ScenarioBound::Explicit = 0, "explicit", "The paper's closed form ceil((2/epsilon)(ln(1/beta) + d))";
        ScenarioBound::CampiGaratti = 1, "campi-garatti", "The exact Campi-Garatti binomial bound";
    }
}

fmu_enum! {
    CostForm, "CostForm", "The form of the storage and demand terms of the cost" {
        CostForm::Norm = 0, "norm", "Norms (paper eq. MPC, an SOCP)";
        CostForm::Quadratic = 1, "quadratic", "Squared norms (paper eqs. 1/3, a QP)";
    }
}

fmu_enum! {
    DemandSource, "DemandSource", "Where the demand over the horizon comes from" {
        DemandSource::Table = 0, "table", "The daily demand table of demand_file";
        DemandSource::Input = 1, "input", "The demand input of the step, held over the horizon";
    }
}

fmu_enum! {
    ScenarioModel, "ScenarioModel", "The scenario model of the strategies that use one" {
        ScenarioModel::ProphetDailyAr = 0, ScenarioModel::ProphetDailyAr.name(), "Prophet on daily log means with AR(2) errors, held hourly";
        ScenarioModel::ProphetHourly = 1, ScenarioModel::ProphetHourly.name(), "The paper's Prophet on the hourly series";
    }
}

fmu_enum! {
    DryConstraint, "DryConstraint", "Storage above dry_level at every hour in every scenario" {
        DryConstraint::None = 0, DryConstraint::None.as_str(), "No level rows (the paper's formulation)";
        DryConstraint::Scenario = 1, DryConstraint::Scenario.as_str(), "Hard rows; an infeasible step solves the soft version and reports a degraded plan";
        DryConstraint::SoftScenario = 2, DryConstraint::SoftScenario.as_str(), "Exact l1 penalty";
    }
}

fmu_enum! {
    PlanStatus, "PlanStatus", "How the step's plan was obtained" {
        PlanStatus::Optimal = 0, "optimal", "Solved and certified by the independent optimality check";
        PlanStatus::Degraded = 1, "degraded", "From the backend, not certified";
        PlanStatus::Fallback = 2, "fallback", "The backend failed; the documented fallback plan";
    }
}

/// The solver backend, by its name in [`crate::mpc::SOLVER_NAMES`] (a test checks the two
/// lists are the same).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Solver {
    /// The structured IPM, with Clarabel whenever it does not certify its plan.
    StructuredClarabel,
    /// The structured IPM alone.
    Structured,
    /// Clarabel alone.
    Clarabel,
}

impl Solver {
    /// The backend's name, as [`crate::mpc::make_solver`] takes it.
    pub const fn name(self) -> &'static str {
        match self {
            Solver::StructuredClarabel => "structured+clarabel",
            Solver::Structured => "structured",
            Solver::Clarabel => "clarabel",
        }
    }

    /// Every backend.
    pub const ALL: [Solver; 3] = [
        Solver::StructuredClarabel,
        Solver::Structured,
        Solver::Clarabel,
    ];

    /// The backend named `name`, if it is one.
    pub fn from_name(name: &str) -> Option<Solver> {
        Solver::ALL.into_iter().find(|s| s.name() == name)
    }

    /// The library's default backend ([`DEFAULT_SOLVER`]; a test checks it is one of these).
    pub fn default_backend() -> Solver {
        Solver::from_name(DEFAULT_SOLVER).unwrap_or(Solver::StructuredClarabel)
    }
}

fmu_enum! {
    Solver, "Solver", "The solver backend of the scenario problem" {
        Solver::StructuredClarabel = 0, Solver::StructuredClarabel.name(), "The structured IPM; Clarabel whenever it does not certify its plan";
        Solver::Structured = 1, Solver::Structured.name(), "The structured IPM alone";
        Solver::Clarabel = 2, Solver::Clarabel.name(), "Clarabel alone";
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fmi::settings::FmuEnum;

    fn round_trip<E: FmuEnum + std::fmt::Debug>() {
        for item in E::TYPE.items {
            let value = E::from_code(item.value).unwrap();
            assert_eq!(value.code(), item.value);
            assert_eq!(value.item_name(), item.name);
        }
        let codes: Vec<i32> = E::TYPE.items.iter().map(|i| i.value).collect();
        assert_eq!(
            codes,
            (0..codes.len() as i32).collect::<Vec<_>>(),
            "{}",
            E::TYPE.name
        );
        assert!(E::from_code(codes.len() as i32).is_none());
    }

    #[test]
    fn every_enumeration_round_trips_its_codes_and_names() {
        round_trip::<Strategy>();
        round_trip::<ScenarioBound>();
        round_trip::<CostForm>();
        round_trip::<DemandSource>();
        round_trip::<ScenarioModel>();
        round_trip::<DryConstraint>();
        round_trip::<PlanStatus>();
        round_trip::<Solver>();
    }

    #[test]
    fn the_solver_items_are_the_backends_the_library_has() {
        let mut items: Vec<&str> = Solver::TYPE.items.iter().map(|i| i.name).collect();
        let mut names = crate::mpc::SOLVER_NAMES.to_vec();
        items.sort_unstable();
        names.sort_unstable();
        assert_eq!(items, names);
        assert_eq!(Solver::default_backend().name(), DEFAULT_SOLVER);
    }

    #[test]
    fn the_names_are_the_enums_own() {
        for s in Strategy::ALL {
            assert_eq!(s.item_name(), s.name());
        }
        for m in ScenarioModel::ALL {
            assert_eq!(m.item_name(), m.name());
        }
        for c in [CostForm::Norm, CostForm::Quadratic] {
            assert_eq!(c.item_name(), c.as_str());
        }
        for p in [
            PlanStatus::Optimal,
            PlanStatus::Degraded,
            PlanStatus::Fallback,
        ] {
            assert_eq!(p.item_name(), p.as_str());
        }
        for d in [
            DryConstraint::None,
            DryConstraint::Scenario,
            DryConstraint::SoftScenario,
        ] {
            assert_eq!(Some(d), DryConstraint::from_name(d.item_name()));
        }
    }
}
