//! The checks every model's settings table must pass (test builds only), run by each model's
//! tests on its own table: every setting is a row of the model's variable table, round-trips
//! through the model's get/set by its value reference, and appears in both
//! modelDescription.xml with its declared bounds.

use crate::fmi::model::{FmuModel, Resources, Start, VarType, Variable};
use crate::fmi::ModelEntry;

/// A value of the row's type other than its start, within its bounds (an Enumeration's
/// other item).
fn other_value(row: &Variable) -> Start {
    match row.start {
        Start::Real(x) => Start::Real(match (row.min, row.max) {
            (Some(lo), Some(hi)) if x + 1e-3 * (hi - lo).min(1.0) <= hi => {
                x + 1e-3 * (hi - lo).min(1.0)
            }
            (Some(lo), _) => lo,
            _ => x + 1.0,
        }),
        Start::Integer(x) => Start::Integer(if row.max.is_some_and(|hi| f64::from(x) >= hi) {
            x - 1
        } else {
            x + 1
        }),
        Start::Boolean(b) => Start::Boolean(!b),
        Start::String(_) => Start::String("other.csv"),
        Start::Enumeration(code) => {
            let items = row
                .enumeration
                .expect("an Enumeration row has its type")
                .items;
            Start::Enumeration(items.iter().find(|i| i.value != code).unwrap().value)
        }
        other => panic!("{}: a setting without a start value ({other:?})", row.name),
    }
}

/// Asserts that `model` reads `value` for `row`.
fn assert_reads<M: FmuModel>(model: &M, row: &Variable, value: Start) {
    match value {
        Start::Real(x) => assert_eq!(model.get_real(row.vr), x, "{}", row.name),
        Start::Integer(x) | Start::Enumeration(x) => {
            assert_eq!(model.get_integer(row.vr), x, "{}", row.name)
        }
        Start::Boolean(b) => assert_eq!(model.get_boolean(row.vr), b, "{}", row.name),
        Start::String(text) => assert_eq!(model.get_string(row.vr), text, "{}", row.name),
        other => panic!("{}: {other:?}", row.name),
    }
}

/// Every row of `settings` is the row of the same name in `M`'s variable table, a fresh
/// instance reads its start value, and a value set by its value reference (another value
/// within its bounds) is read back. The values are set one after the other on one instance,
/// and each is read again at the end, so a setting whose set moved another is caught.
pub fn every_setting_round_trips<M: FmuModel>(settings: &[Variable]) {
    assert!(!settings.is_empty());
    let mut model = M::instantiate(&Resources::default()).unwrap();
    for row in settings {
        let table = M::variables()
            .iter()
            .find(|v| v.name == row.name)
            .unwrap_or_else(|| panic!("{} is not in the variable table", row.name));
        assert_eq!(format!("{table:?}"), format!("{row:?}"));
        assert_reads(&model, row, row.start);
        match other_value(row) {
            Start::Real(x) => model.set_real(row.vr, x),
            Start::Integer(x) | Start::Enumeration(x) => model.set_integer(row.vr, x),
            Start::Boolean(b) => model.set_boolean(row.vr, b),
            Start::String(text) => model.set_string(row.vr, text),
            _ => unreachable!(),
        }
        assert_reads(&model, row, other_value(row));
    }
    for row in settings {
        assert_reads(&model, row, other_value(row));
    }
}

/// The text of the element of variable `name` in `xml` that carries its type's attributes:
/// FMI 2.0 the type element inside the ScalarVariable, FMI 3.0 the variable's own element.
fn type_element<'a>(xml: &'a str, fmi2: bool, name: &str) -> &'a str {
    let at = if fmi2 {
        xml.find(&format!("<ScalarVariable name=\"{name}\""))
    } else {
        [
            "Float64",
            "Int32",
            "Int64",
            "Boolean",
            "String",
            "Enumeration",
        ]
        .iter()
        .find_map(|element| xml.find(&format!("<{element} name=\"{name}\"")))
    }
    .unwrap_or_else(|| panic!("{name} is not a variable of the XML"));
    let end = xml[at..].find('>').unwrap() + at;
    if fmi2 {
        let close = xml[end..].find("/>").unwrap() + end;
        &xml[end..close]
    } else {
        &xml[at..end]
    }
}

/// Every row of `settings` is declared in both modelDescription.xml of `entry` with the same
/// bounds (none where it has none) and, for an Enumeration, its declared type.
pub fn every_setting_appears_in_both_xmls(entry: &'static ModelEntry, settings: &[Variable]) {
    let xml2 = crate::fmi2::xml::model_description(entry);
    let xml3 = crate::fmi3::xml::model_description(entry).unwrap();
    for row in settings {
        for (xml, fmi2) in [(&xml2, true), (&xml3, false)] {
            let text = type_element(xml, fmi2, row.name);
            let integer = row.var_type() == VarType::Integer;
            let fmt = |x: f64| {
                if integer {
                    format!("{}", x as i64)
                } else {
                    format!("{x:?}")
                }
            };
            for (attribute, bound) in [("min", row.min), ("max", row.max)] {
                match bound {
                    Some(b) => assert!(
                        text.contains(&format!(r#" {attribute}="{}""#, fmt(b))),
                        "{}: {attribute} {b} not in {text}",
                        row.name
                    ),
                    None => assert!(
                        !text.contains(&format!(" {attribute}=")),
                        "{}: {text}",
                        row.name
                    ),
                }
            }
            if let Some(t) = row.enumeration {
                assert!(
                    text.contains(&format!(r#"declaredType="{}""#, t.name)),
                    "{text}"
                );
            }
        }
    }
}
