//! The verification targets: read from a committed TOML file (docs/verify-targets.toml, built
//! into `lario verify` and overridable with `--targets`), judged on a run's scores.
//!
//! Each `[[target]]` names a quantity, the origins it is counted at, and the bounds it must
//! meet: the coverage of the 10–90 % band (the interval count, [`super::scores`]), each tail,
//! the CRPS skill against the climatology ensemble, and the MAE of the ensemble mean against
//! point references. A target `by_month` is judged in every month and lead separately (a
//! cell each); it passes when every verified cell passes.

use serde::{Deserialize, Serialize};

use super::scores::Summary;
use super::{DailyQuantity, Origins, Source, Target, VerifyResults, VerifySettings};
use crate::forecast::ScenarioModel;

/// The committed targets, as built into the binary.
pub const BUILT_IN: &str = include_str!("../../docs/verify-targets.toml");

/// Where the built-in targets come from, for the report.
pub const BUILT_IN_PATH: &str = "docs/verify-targets.toml";

/// The targets file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TargetsFile {
    /// The targets, in the report's order.
    #[serde(rename = "target")]
    pub targets: Vec<TargetSpec>,
}

/// One target.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TargetSpec {
    /// Short name (the report's row).
    pub name: String,
    /// What it asks, in words.
    pub description: String,
    /// `mean24`, `hourly`, `hourly-ahead` (the hourly part), or `day`, `cumulative` (leads of
    /// days).
    pub quantity: String,
    /// `00:00` or `all`.
    pub origins: String,
    /// Leads of days judged (`day` and `cumulative`).
    #[serde(default)]
    pub lead_days: Vec<usize>,
    /// Judged in each month separately.
    #[serde(default)]
    pub by_month: bool,
    /// The band's coverage must lie in [lo, hi].
    #[serde(default)]
    pub coverage: Option<[f64; 2]>,
    /// Each tail (below p10, above p90) must lie in [lo, hi].
    #[serde(default)]
    pub tails: Option<[f64; 2]>,
    /// The CRPS skill against climatology must be at least this.
    #[serde(default)]
    pub skill_at_least: Option<f64>,
    /// The CRPS skill against climatology must be above this.
    #[serde(default)]
    pub skill_above: Option<f64>,
    /// The MAE of the ensemble mean must be below these references' (`persistence`,
    /// `last-hour`).
    #[serde(default)]
    pub mae_below: Vec<String>,
    /// The models it applies to (empty: every model verified).
    #[serde(default)]
    pub models: Vec<String>,
}

/// What a quantity is scored on.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Quantity {
    Hourly(Target),
    Daily(DailyQuantity),
}

impl TargetSpec {
    fn quantity(&self) -> Result<Quantity, String> {
        Ok(match self.quantity.as_str() {
            "mean24" => Quantity::Hourly(Target::Mean24),
            "hourly" => Quantity::Hourly(Target::Hourly),
            "hourly-ahead" => Quantity::Hourly(Target::HourlyAhead),
            other => Quantity::Daily(DailyQuantity::from_name(other).ok_or_else(|| {
                format!(
                    "target {:?}: quantity {other:?} (mean24, hourly, hourly-ahead, day or \
                     cumulative)",
                    self.name
                )
            })?),
        })
    }

    fn origins(&self) -> Result<Origins, String> {
        Origins::from_name(&self.origins).ok_or_else(|| {
            format!(
                "target {:?}: origins {:?} (00:00 or all)",
                self.name, self.origins
            )
        })
    }

    fn check(&self) -> Result<(), String> {
        let quantity = self.quantity()?;
        self.origins()?;
        if matches!(quantity, Quantity::Daily(_)) && self.lead_days.is_empty() {
            return Err(format!("target {:?}: no lead_days", self.name));
        }
        for range in [self.coverage, self.tails].into_iter().flatten() {
            if !(0.0..=1.0).contains(&range[0]) || !(range[0]..=1.0).contains(&range[1]) {
                return Err(format!(
                    "target {:?}: range {range:?} is not within [0, 1]",
                    self.name
                ));
            }
        }
        for name in &self.mae_below {
            if !["persistence", "last-hour"].contains(&name.as_str()) {
                return Err(format!(
                    "target {:?}: mae_below {name:?} (persistence or last-hour)",
                    self.name
                ));
            }
        }
        for name in &self.models {
            ScenarioModel::from_name(name).map_err(|e| format!("target {:?}: {e}", self.name))?;
        }
        Ok(())
    }

    fn applies_to(&self, model: ScenarioModel) -> bool {
        self.models.is_empty() || self.models.iter().any(|m| m == model.name())
    }
}

/// Parses and checks a targets file.
pub fn parse(text: &str) -> Result<TargetsFile, String> {
    let file: TargetsFile = toml::from_str(text).map_err(|e| e.to_string())?;
    for target in &file.targets {
        target.check()?;
    }
    Ok(file)
}

/// One judged cell of a target (a month and a lead, or the whole run).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Cell {
    /// `all`, or the month, and the lead (`-` for the hourly part).
    pub label: String,
    /// Cases.
    pub n: usize,
    /// Coverage of the band.
    pub coverage: f64,
    /// Below p10.
    pub below_p10: f64,
    /// Above p90.
    pub above_p90: f64,
    /// CRPS skill against climatology.
    pub skill: f64,
    /// Whether every bound holds.
    pub pass: bool,
    /// The bounds that fail, in words.
    pub failures: Vec<String>,
}

/// A target judged for one model.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Outcome {
    /// The target.
    pub target: String,
    /// Its description.
    pub description: String,
    /// The model.
    pub model: String,
    /// Verified cells.
    pub cells: Vec<Cell>,
    /// Cells that pass.
    pub passed: usize,
    /// Every verified cell passes (and there is one).
    pub pass: bool,
}

fn skill(model: &Summary, climatology: &Summary) -> f64 {
    1.0 - model.crps / climatology.crps
}

fn judge(
    spec: &TargetSpec,
    label: String,
    summary: &Summary,
    climatology: &Summary,
    references: &[(String, Summary)],
) -> Cell {
    let mut failures = Vec::new();
    let skill = skill(summary, climatology);
    let pct = |v: f64| format!("{:.1} %", 100.0 * v);
    if let Some([lo, hi]) = spec.coverage {
        if !(lo..=hi).contains(&summary.coverage) {
            failures.push(format!(
                "coverage {} outside {}–{}",
                pct(summary.coverage),
                pct(lo),
                pct(hi)
            ));
        }
    }
    if let Some([lo, hi]) = spec.tails {
        for (name, tail) in [
            ("below p10", summary.below_p10),
            ("above p90", summary.above_p90),
        ] {
            if !(lo..=hi).contains(&tail) {
                failures.push(format!(
                    "{name} {} outside {}–{}",
                    pct(tail),
                    pct(lo),
                    pct(hi)
                ));
            }
        }
    }
    if let Some(at_least) = spec.skill_at_least {
        if !(skill >= at_least) {
            failures.push(format!("skill {skill:.3} below {at_least}"));
        }
    }
    if let Some(above) = spec.skill_above {
        if !(skill > above) {
            failures.push(format!("skill {skill:.3} not above {above}"));
        }
    }
    for (name, reference) in references {
        if !(summary.mae < reference.mae) {
            failures.push(format!(
                "MAE {:.2} not below {name}'s {:.2}",
                summary.mae, reference.mae
            ));
        }
    }
    Cell {
        label,
        n: summary.n,
        coverage: summary.coverage,
        below_p10: summary.below_p10,
        above_p90: summary.above_p90,
        skill,
        pass: failures.is_empty(),
        failures,
    }
}

/// Judges every target on a run, for every model it applies to.
pub fn evaluate(
    file: &TargetsFile,
    settings: &VerifySettings,
    results: &VerifyResults,
) -> Result<Vec<Outcome>, String> {
    let mut outcomes = Vec::new();
    for spec in &file.targets {
        let quantity = spec.quantity()?;
        let origins = spec.origins()?;
        for &model in settings.models.iter().filter(|m| spec.applies_to(**m)) {
            let mut cells = Vec::new();
            // (label, months) groups: each month of a target by month (leads of days only).
            let groups: Vec<(String, Vec<u32>)> =
                if spec.by_month && matches!(quantity, Quantity::Daily(_)) {
                    settings
                        .months
                        .iter()
                        .map(|&m| (format!("{m:02}"), vec![m]))
                        .collect()
                } else {
                    vec![("all".into(), settings.months.clone())]
                };
            let summary_of = |source: Source, months: &[u32], lead: Option<usize>| match quantity {
                Quantity::Hourly(target) => results
                    .tallies
                    .get(&(source, origins, target))
                    .cloned()
                    .unwrap_or_default()
                    .summary(),
                Quantity::Daily(q) => results
                    .daily_tally(source, origins, months, lead.unwrap_or(0), q)
                    .summary(),
            };
            let leads: Vec<Option<usize>> = match quantity {
                Quantity::Hourly(_) => vec![None],
                Quantity::Daily(_) => spec.lead_days.iter().map(|&l| Some(l)).collect(),
            };
            for (month_label, months) in &groups {
                for &lead in &leads {
                    let summary = summary_of(Source::Model(model), months, lead);
                    if summary.n == 0 {
                        continue;
                    }
                    let climatology = summary_of(Source::Climatology, months, lead);
                    let references: Vec<(String, Summary)> = spec
                        .mae_below
                        .iter()
                        .map(|name| {
                            let source = if name == "last-hour" {
                                Source::LastHour
                            } else {
                                Source::Persistence
                            };
                            (name.clone(), summary_of(source, months, lead))
                        })
                        .collect();
                    let label = match lead {
                        Some(l) => format!("{month_label}, {l} d"),
                        None => month_label.clone(),
                    };
                    cells.push(judge(spec, label, &summary, &climatology, &references));
                }
            }
            let passed = cells.iter().filter(|c| c.pass).count();
            outcomes.push(Outcome {
                target: spec.name.clone(),
                description: spec.description.clone(),
                model: model.name().into(),
                pass: !cells.is_empty() && passed == cells.len(),
                passed,
                cells,
            });
        }
    }
    Ok(outcomes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_committed_file_parses() {
        let file = parse(BUILT_IN).unwrap();
        assert!(file.targets.len() >= 4);
        assert!(file
            .targets
            .iter()
            .any(|t| t.by_month && t.quantity == "cumulative"));
        assert!(file
            .targets
            .iter()
            .all(|t| !t.description.is_empty() && (t.origins == "00:00" || t.origins == "all")));
    }

    #[test]
    fn bad_files_are_refused_with_the_reason() {
        let one = |body: &str| format!("[[target]]\nname = \"x\"\ndescription = \"d\"\n{body}");
        assert!(parse(&one("quantity = \"weekly\"\norigins = \"all\""))
            .unwrap_err()
            .contains("quantity \"weekly\""));
        assert!(parse(&one("quantity = \"day\"\norigins = \"all\""))
            .unwrap_err()
            .contains("no lead_days"));
        assert!(parse(&one("quantity = \"mean24\"\norigins = \"noon\""))
            .unwrap_err()
            .contains("origins"));
        assert!(parse(&one(
            "quantity = \"mean24\"\norigins = \"all\"\ncoverage = [0.9, 0.8]"
        ))
        .unwrap_err()
        .contains("range"));
        assert!(parse(&one("quantity = \"mean24\"\norigins = \"all\"\nbogus = 1")).is_err());
        assert!(parse(&one(
            "quantity = \"mean24\"\norigins = \"all\"\nmodels = [\"arima\"]"
        ))
        .unwrap_err()
        .contains("arima"));
    }

    #[test]
    fn a_cell_fails_on_each_bound_it_misses() {
        let spec = parse(
            "[[target]]\nname = \"t\"\ndescription = \"d\"\nquantity = \"mean24\"\n\
             origins = \"all\"\ncoverage = [0.75, 0.85]\ntails = [0.05, 0.15]\n\
             skill_above = 0.0\nmae_below = [\"persistence\"]\n",
        )
        .unwrap()
        .targets
        .remove(0);
        let summary = |coverage: f64, below: f64, crps: f64, mae: f64| Summary {
            n: 10,
            coverage,
            below_p10: below,
            above_p90: 1.0 - coverage - below,
            pit_coverage: coverage,
            pit_below: below,
            pit_above: 1.0 - coverage - below,
            crps,
            mae,
            rmse: mae,
            bias: 0.0,
            pit: [0.1; 10],
        };
        let climatology = summary(0.8, 0.1, 10.0, 12.0);
        let persistence = vec![(
            "persistence".to_string(),
            summary(f64::NAN, f64::NAN, 9.0, 9.0),
        )];
        let good = judge(
            &spec,
            "all".into(),
            &summary(0.8, 0.1, 8.0, 8.0),
            &climatology,
            &persistence,
        );
        assert!(good.pass, "{:?}", good.failures);
        assert!((good.skill - 0.2).abs() < 1e-12);
        let bad = judge(
            &spec,
            "all".into(),
            &summary(0.9, 0.02, 11.0, 10.0),
            &climatology,
            &persistence,
        );
        assert!(!bad.pass);
        // Coverage, the lower tail, the skill and the MAE.
        assert_eq!(bad.failures.len(), 4, "{:?}", bad.failures);
    }
}
