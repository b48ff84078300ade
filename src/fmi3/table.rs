//! The FMI 3.0 view of a model's variable table: the same rows, with the scalar families
//! `x[i]` and `x[i,j]` (1-based indices, as the FMI 2.0 structured naming convention writes
//! array elements) folded into one array variable each, `x` with one `Dimension` per index,
//! elements in row-major order (the last index runs fastest, as FMI 3.0 serializes arrays).
//!
//! FMI 3.0 value references are unique over all types (FMI 2.0's are unique per type), so the
//! view numbers its variables anew: 0 is the independent variable `time` the standard asks
//! every FMU to declare, then 1, 2, … in the order of the table, an array taking the place of
//! its first element. The model never sees these numbers: a get or set of an array is a get or
//! set of its elements' FMI 2.0 value references.

use std::collections::HashMap;
use std::sync::{Mutex, OnceLock};

use crate::fmi::instance::ModelEntry;
use crate::fmi::model::{Causality, Dependencies, Initial, VarType, Variability, Variable};

/// The causality of an FMI 3.0 variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality3 {
    /// A parameter that fixes the structure ([`Variable::structural`]): set in Configuration
    /// Mode only.
    StructuralParameter,
    /// As in FMI 2.0.
    Parameter,
    /// As in FMI 2.0.
    CalculatedParameter,
    /// As in FMI 2.0.
    Input,
    /// As in FMI 2.0.
    Output,
    /// As in FMI 2.0.
    Local,
    /// The independent variable, `time`.
    Independent,
}

impl Causality3 {
    /// The XML attribute value.
    pub fn name(self) -> &'static str {
        match self {
            Causality3::StructuralParameter => "structuralParameter",
            Causality3::Parameter => "parameter",
            Causality3::CalculatedParameter => "calculatedParameter",
            Causality3::Input => "input",
            Causality3::Output => "output",
            Causality3::Local => "local",
            Causality3::Independent => "independent",
        }
    }
}

/// The FMI 3.0 name of a base type.
pub fn type_name(var_type: VarType) -> &'static str {
    match var_type {
        VarType::Real => "Float64",
        VarType::Integer => "Int32",
        VarType::Boolean => "Boolean",
        VarType::String => "String",
    }
}

/// One FMI 3.0 variable: a row of the table, a family of rows (an array), or `time`.
#[derive(Debug, Clone)]
pub struct Variable3 {
    /// The name: the row's, or the family's stem.
    pub name: String,
    /// The FMI 3.0 value reference.
    pub vr: u32,
    /// The base type (FMI 2.0's: an Enumeration is an Integer, see `enumeration`).
    pub var_type: VarType,
    /// The Enumeration type of an Enumeration variable (read and set as fmi3Int64).
    pub enumeration: Option<&'static crate::fmi::settings::EnumType>,
    /// Causality.
    pub causality: Causality3,
    /// Variability (`time`: continuous).
    pub variability: Variability,
    /// The `initial` attribute, as the rows give it (`time`: none).
    pub initial: Option<Initial>,
    /// The sizes of the dimensions, outermost first; empty for a scalar.
    pub dimensions: Vec<usize>,
    /// The rows behind it in row-major order: one for a scalar, none for `time`.
    pub elements: Vec<&'static Variable>,
}

impl Variable3 {
    /// The first (or only) row, `None` for `time`.
    pub fn row(&self) -> Option<&'static Variable> {
        self.elements.first().copied()
    }

    /// The number of values a get or set of it moves: 1 for a scalar and `time`.
    pub fn value_count(&self) -> usize {
        self.elements.len().max(1)
    }

    /// Whether it is an array (has a `Dimension`).
    pub fn is_array(&self) -> bool {
        !self.dimensions.is_empty()
    }

    /// Whether it has a start value (inputs and `initial="exact"` variables).
    pub fn has_start(&self) -> bool {
        self.elements.iter().all(|row| row.has_start()) && self.causality != Causality3::Independent
    }
}

/// The FMI 3.0 variables of one model, with the lookups the C functions need.
#[derive(Debug)]
pub struct Table3 {
    /// In XML order: `time`, then the table's order.
    pub variables: Vec<Variable3>,
    by_vr: HashMap<u32, usize>,
    by_row: HashMap<&'static str, (usize, usize)>,
}

impl Table3 {
    /// The variable with FMI 3.0 value reference `vr`.
    pub fn by_vr(&self, vr: u32) -> Option<&Variable3> {
        self.by_vr.get(&vr).map(|&i| &self.variables[i])
    }

    /// The variable a table row belongs to and the row's 1-based element index in it (0 for a
    /// scalar), by the row's name.
    pub fn of_row(&self, name: &str) -> Option<(&Variable3, usize)> {
        self.by_row.get(name).map(|&(i, element)| {
            let v = &self.variables[i];
            (v, if v.is_array() { element + 1 } else { 0 })
        })
    }

    /// Whether any variable is a structural parameter.
    pub fn has_structural_parameters(&self) -> bool {
        self.variables
            .iter()
            .any(|v| v.causality == Causality3::StructuralParameter)
    }
}

/// One dependency of an unknown, as fmi3GetVariableDependencies gives it: the independent's
/// value reference and its 1-based element index, 0 when it is a scalar or the dependency
/// holds for every element of the array.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub struct Dependency3 {
    /// The independent (a known: an input or a parameter).
    pub vr: u32,
    /// Its element, 1-based; 0 for all of them.
    pub element: usize,
}

impl Table3 {
    /// What `unknown` depends on from the model's declaration: at a communication point
    /// (`initial` false: the Output element's direct feedthrough) or in Initialization Mode
    /// (`initial` true: the InitialUnknown element). `None` when the model declares nothing for
    /// it, which means every known. An array whose every element is a dependency is one entry.
    pub fn declared_dependencies(
        &self,
        declared: &[Dependencies],
        unknown: &Variable3,
        initial: bool,
    ) -> Option<Vec<Dependency3>> {
        let mut names: Vec<&str> = Vec::new();
        for row in &unknown.elements {
            let d = declared.iter().find(|d| d.output == row.name)?;
            names.extend(if initial { &d.initial } else { &d.feedthrough });
        }
        Some(self.collapse(&names))
    }

    /// Every known of the mode, for an unknown the model declares nothing for: the inputs, and
    /// in Initialization Mode also the parameters with a start value.
    pub fn all_knowns(&self, initial: bool) -> Vec<Dependency3> {
        let names: Vec<&str> = self
            .variables
            .iter()
            .filter(|v| match v.causality {
                Causality3::Input => true,
                Causality3::Parameter | Causality3::StructuralParameter => initial,
                _ => false,
            })
            .flat_map(|v| v.elements.iter().map(|r| r.name))
            .collect();
        self.collapse(&names)
    }

    fn collapse(&self, names: &[&str]) -> Vec<Dependency3> {
        let mut by_variable: Vec<(usize, Vec<usize>)> = Vec::new();
        for name in names {
            let Some(&(i, element)) = self.by_row.get(name) else {
                continue;
            };
            match by_variable.iter_mut().find(|(v, _)| *v == i) {
                Some((_, elements)) => elements.push(element),
                None => by_variable.push((i, vec![element])),
            }
        }
        let mut out = Vec::new();
        for (i, mut elements) in by_variable {
            let v = &self.variables[i];
            elements.sort_unstable();
            elements.dedup();
            if !v.is_array() || elements.len() == v.value_count() {
                out.push(Dependency3 {
                    vr: v.vr,
                    element: 0,
                });
            } else {
                out.extend(elements.iter().map(|e| Dependency3 {
                    vr: v.vr,
                    element: e + 1,
                }));
            }
        }
        out.sort_unstable();
        out
    }
}

/// `("x", [2, 3])` for `x[2,3]`: the stem and the 1-based indices, `None` for a plain name.
/// The form is FMI 2.0's structured naming of array elements (its section 2.2.9: one bracket,
/// indices separated by commas); `x[2][3]` is not an FMI 2.0 element name and is not split.
pub fn split_indices(name: &str) -> Option<(&str, Vec<usize>)> {
    let open = name.find('[')?;
    let (stem, rest) = name.split_at(open);
    let inner = rest.strip_prefix('[')?.strip_suffix(']')?;
    let mut indices = Vec::new();
    for part in inner.split(',') {
        let index: usize = part.parse().ok()?;
        if index == 0 {
            return None;
        }
        indices.push(index);
    }
    (!stem.is_empty() && !indices.is_empty()).then_some((stem, indices))
}

/// Builds the FMI 3.0 view of `rows`. An error names the family whose rows do not make an
/// array: a missing or repeated element, a rank that varies, or elements that differ in
/// anything but their start value and description (an array has one description: its first
/// element's).
pub fn derive(rows: &'static [Variable]) -> Result<Table3, String> {
    // The families, in the order of their first row.
    let mut families: Vec<Family> = Vec::new();
    let mut order: Vec<Result<&'static Variable, usize>> = Vec::new();
    for row in rows {
        match split_indices(row.name) {
            None => order.push(Ok(row)),
            Some((stem, indices)) => match families.iter_mut().position(|(s, _)| *s == stem) {
                Some(f) => families[f].1.push((indices, row)),
                None => {
                    order.push(Err(families.len()));
                    families.push((stem, vec![(indices, row)]));
                }
            },
        }
    }
    let mut variables = vec![Variable3 {
        name: "time".into(),
        vr: 0,
        var_type: VarType::Real,
        enumeration: None,
        causality: Causality3::Independent,
        variability: Variability::Continuous,
        initial: None,
        dimensions: Vec::new(),
        elements: Vec::new(),
    }];
    for item in order {
        let vr = variables.len() as u32;
        let (name, dimensions, elements) = match item {
            Ok(row) => (row.name.to_string(), Vec::new(), vec![row]),
            Err(f) => {
                let (stem, members) = &mut families[f];
                let (dimensions, elements) = fold_family(stem, members)?;
                (stem.to_string(), dimensions, elements)
            }
        };
        let row = elements[0];
        let causality = match row.causality {
            Causality::Parameter if row.structural => Causality3::StructuralParameter,
            Causality::Parameter => Causality3::Parameter,
            Causality::CalculatedParameter => Causality3::CalculatedParameter,
            Causality::Input => Causality3::Input,
            Causality::Output => Causality3::Output,
            Causality::Local => Causality3::Local,
        };
        if row.structural && row.causality != Causality::Parameter {
            return Err(format!(
                "{name}: only a parameter can be structural, it is {:?}",
                row.causality
            ));
        }
        variables.push(Variable3 {
            name,
            vr,
            var_type: row.var_type(),
            enumeration: row.enumeration,
            causality,
            variability: row.variability,
            initial: row.initial(),
            dimensions,
            elements,
        });
    }
    let mut by_vr = HashMap::new();
    let mut by_row = HashMap::new();
    let mut names = std::collections::HashSet::new();
    for (i, v) in variables.iter().enumerate() {
        if !names.insert(v.name.clone()) {
            return Err(format!(
                "the name {:?} is both a variable and an array's stem",
                v.name
            ));
        }
        by_vr.insert(v.vr, i);
        for (element, row) in v.elements.iter().enumerate() {
            by_row.insert(row.name, (i, element));
        }
    }
    Ok(Table3 {
        variables,
        by_vr,
        by_row,
    })
}

/// A family being gathered: its stem and its rows with their indices.
type Family = (&'static str, Vec<(Vec<usize>, &'static Variable)>);

/// The dimensions and the row-major rows of one family, or why its rows are not an array.
fn fold_family(
    stem: &str,
    members: &mut [(Vec<usize>, &'static Variable)],
) -> Result<(Vec<usize>, Vec<&'static Variable>), String> {
    let rank = members[0].0.len();
    if members.iter().any(|(indices, _)| indices.len() != rank) {
        return Err(format!(
            "the elements of {stem} do not all have {rank} indices"
        ));
    }
    let dimensions: Vec<usize> = (0..rank)
        .map(|d| members.iter().map(|(ix, _)| ix[d]).max().unwrap_or(0))
        .collect();
    let count: usize = dimensions.iter().product();
    members.sort_by(|a, b| a.0.cmp(&b.0));
    let distinct = members.windows(2).all(|w| w[0].0 != w[1].0);
    if members.len() != count || !distinct {
        return Err(format!(
            "{stem} has {} elements, not the {count} of a full {dimensions:?} array \
             (an element is missing or repeated)",
            members.len()
        ));
    }
    let first = members[0].1;
    for (_, row) in members.iter() {
        let same = row.causality == first.causality
            && row.variability == first.variability
            && row.var_type() == first.var_type()
            && row.enumeration.map(|t| t.name) == first.enumeration.map(|t| t.name)
            && row.initial() == first.initial()
            && row.unit == first.unit
            && row.min == first.min
            && row.max == first.max
            && row.structural == first.structural;
        if !same {
            return Err(format!(
                "{} differs from {} in more than its start value and description, so {stem} is \
                 no array",
                row.name, first.name
            ));
        }
    }
    Ok((dimensions, members.iter().map(|(_, row)| *row).collect()))
}

/// The FMI 3.0 view of `entry`'s table, derived once per model and kept for the process.
pub fn table_of(entry: &ModelEntry) -> Result<&'static Table3, String> {
    type Cache = Mutex<Vec<(&'static str, Result<&'static Table3, String>)>>;
    static CACHE: OnceLock<Cache> = OnceLock::new();
    let cache = CACHE.get_or_init(|| Mutex::new(Vec::new()));
    let mut cache = cache
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    let id = entry.info.model_identifier;
    if let Some((_, table)) = cache.iter().find(|(k, _)| *k == id) {
        return table.clone();
    }
    let table = derive((entry.variables)())
        .map(|t| &*Box::leak(Box::new(t)))
        .map_err(|e| format!("the variables of {id} make no FMI 3.0 table: {e}"));
    cache.push((id, table.clone()));
    table
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fmi::model::{var, Start};

    fn leak(rows: Vec<Variable>) -> &'static [Variable] {
        Box::leak(rows.into_boxed_slice())
    }

    fn name(text: String) -> &'static str {
        Box::leak(text.into_boxed_str())
    }

    /// A small table with a 2-D family `ensemble[m,h]` (2 × 3), a 1-D family `weights[m]` and
    /// a structural parameter, rows deliberately out of order.
    fn small_table() -> &'static [Variable] {
        let mut rows = vec![
            var(
                "members",
                0,
                Causality::Parameter,
                Variability::Fixed,
                Start::Integer(2),
                None,
                "m",
            )
            .bounded(1.0, 2.0)
            .structural(),
            var(
                "level",
                0,
                Causality::Input,
                Variability::Continuous,
                Start::Real(0.5),
                Some("m"),
                "l",
            ),
        ];
        for (m, h) in [(2, 1), (1, 1), (1, 2), (1, 3), (2, 2), (2, 3)] {
            rows.push(var(
                name(format!("ensemble[{m},{h}]")),
                10 + 3 * (m - 1) + (h - 1),
                Causality::Input,
                Variability::Continuous,
                Start::Real((10 * m + h) as f64),
                Some("m3/s"),
                "member m, hour h",
            ));
        }
        for m in 1..=2u32 {
            rows.push(var(
                name(format!("weights[{m}]")),
                20 + m,
                Causality::Input,
                Variability::Continuous,
                Start::Real(1.0),
                None,
                "weight",
            ));
        }
        rows.push(var(
            "out",
            1,
            Causality::Output,
            Variability::Discrete,
            Start::RealCalculated,
            None,
            "o",
        ));
        leak(rows)
    }

    #[test]
    fn a_two_dimensional_family_becomes_one_row_major_array() {
        let table = derive(small_table()).unwrap();
        let names: Vec<&str> = table.variables.iter().map(|v| v.name.as_str()).collect();
        assert_eq!(
            names,
            ["time", "members", "level", "ensemble", "weights", "out"]
        );
        let vrs: Vec<u32> = table.variables.iter().map(|v| v.vr).collect();
        assert_eq!(
            vrs,
            [0, 1, 2, 3, 4, 5],
            "FMI 3.0 value references are unique over all types"
        );
        let ensemble = table.by_vr(3).unwrap();
        assert_eq!(ensemble.dimensions, [2, 3]);
        let order: Vec<&str> = ensemble.elements.iter().map(|r| r.name).collect();
        assert_eq!(
            order,
            [
                "ensemble[1,1]",
                "ensemble[1,2]",
                "ensemble[1,3]",
                "ensemble[2,1]",
                "ensemble[2,2]",
                "ensemble[2,3]"
            ]
        );
        assert_eq!(ensemble.value_count(), 6);
        assert_eq!(table.by_vr(4).unwrap().dimensions, [2]);
        assert_eq!(
            table.by_vr(1).unwrap().causality,
            Causality3::StructuralParameter
        );
        assert_eq!(table.by_vr(2).unwrap().dimensions, Vec::<usize>::new());
        let (v, element) = table.of_row("ensemble[2,1]").unwrap();
        assert_eq!((v.name.as_str(), element), ("ensemble", 4));
        assert_eq!(table.of_row("level").unwrap().1, 0);
    }

    #[test]
    fn a_family_with_a_hole_or_mixed_rows_is_refused() {
        let mut rows: Vec<Variable> = small_table().to_vec();
        rows.retain(|r| r.name != "ensemble[2,2]");
        let error = derive(leak(rows)).unwrap_err();
        assert!(error.contains("ensemble has 5 elements"), "{error}");

        let mut rows: Vec<Variable> = small_table().to_vec();
        rows[3].unit = None;
        let error = derive(leak(rows)).unwrap_err();
        assert!(error.contains("so ensemble is no array"), "{error}");

        // Descriptions may name the element; the array takes the first one's.
        let mut rows: Vec<Variable> = small_table().to_vec();
        rows[2].description = "member 2, hour 1";
        let table = derive(leak(rows)).unwrap();
        assert_eq!(
            table.by_vr(3).unwrap().row().unwrap().description,
            "member m, hour h"
        );
    }

    #[test]
    fn names_split_into_stem_and_indices() {
        assert_eq!(split_indices("forecast[12]"), Some(("forecast", vec![12])));
        assert_eq!(split_indices("e[3,48]"), Some(("e", vec![3, 48])));
        assert_eq!(
            split_indices("e[3][48]"),
            None,
            "not an FMI 2.0 element name"
        );
        assert_eq!(split_indices("plain"), None);
        assert_eq!(split_indices("x[0]"), None, "indices are 1-based");
        assert_eq!(split_indices("x[1]y"), None);
    }

    #[test]
    fn the_models_tables_fold_their_forecast() {
        for entry in crate::models::registry() {
            let table = table_of(entry).unwrap();
            assert_eq!(table.variables[0].causality, Causality3::Independent);
        }
        let mpc = crate::models::by_identifier("ScenarioMPC").unwrap();
        let table = table_of(mpc).unwrap();
        let forecast = table
            .variables
            .iter()
            .find(|v| v.name == "forecast")
            .unwrap();
        assert_eq!(
            forecast.dimensions,
            [crate::models::scenario_mpc::HORIZON_MAX]
        );
        let horizon = table
            .variables
            .iter()
            .find(|v| v.name == "horizon")
            .unwrap();
        assert_eq!(horizon.causality, Causality3::StructuralParameter);
    }
}
