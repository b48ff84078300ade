//! What both modelDescription.xml writers (and fmu-build's SSP writer) share: XML escaping, the
//! number format, and the variable table as Markdown for the README.

use std::fmt::Write;

use super::instance::{FmiVersion, Interface, ModelEntry};
use super::model::{Causality, Start, Variable};

/// A Real in the shortest form that reads back to the same f64.
pub fn real(x: f64) -> String {
    format!("{x:?}")
}

/// `text` with the characters XML gives a meaning to in attribute values replaced by entities.
pub fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The FMI 2.0 variable table as a Markdown table (name, causality, type, unit, start value,
/// description), for the README: generated, so the documentation cannot drift from the
/// table. Consecutive array elements `x[1]` … `x[n]` that differ only in their index share
/// one row. For an FMI 2.0 variant ([`Interface::Fmi2Variant`]) only the rows it adds to the
/// model's own FMI 2.0 FMU: its families.
pub fn variable_table_markdown(entry: &'static ModelEntry) -> String {
    let rows: Vec<Variable> = match (entry.interface, entry.info.fmi2_variant) {
        (Interface::Fmi2Variant, Some(variant)) => entry
            .variables_for(FmiVersion::Fmi2)
            .iter()
            .filter(|v| variant.holds(v))
            .copied()
            .collect(),
        _ => entry.variables_for(FmiVersion::Fmi2).to_vec(),
    };
    let variables = rows.as_slice();
    let mut out = String::from("| name | causality | type | unit | start | description |\n");
    out.push_str("|---|---|---|---|---|---|\n");
    let mut i = 0;
    while i < variables.len() {
        let v = &variables[i];
        let mut last = i;
        if let Some((stem, _)) = array_element(v.name) {
            while let Some(next) = variables.get(last + 1) {
                let same = array_element(next.name).is_some_and(|(s, _)| s == stem)
                    && next.causality == v.causality
                    && next.start == v.start
                    && next.unit == v.unit
                    && next.description == v.description;
                if !same {
                    break;
                }
                last += 1;
            }
        }
        let name = if last > i {
            format!("`{}` … `{}`", v.name, variables[last].name)
        } else {
            format!("`{}`", v.name)
        };
        let causality = match v.causality {
            Causality::Parameter => "parameter",
            Causality::CalculatedParameter => "calculated parameter",
            Causality::Input => "input",
            Causality::Output => "output",
            Causality::Local => "local",
        };
        let start = match v.start {
            Start::Real(x) => real(x),
            Start::Integer(x) => x.to_string(),
            Start::Boolean(x) => x.to_string(),
            Start::String(x) => format!("`{x}`"),
            Start::Enumeration(code) => match v.enumeration.and_then(|t| t.item(code)) {
                Some(item) => format!("`{}`", item.name),
                None => code.to_string(),
            },
            Start::RealCalculated
            | Start::BooleanCalculated
            | Start::IntegerCalculated
            | Start::EnumerationCalculated => String::new(),
        };
        let _ = writeln!(
            out,
            "| {name} | {causality} | {} | {} | {start} | {} |",
            v.type_element(),
            v.unit.unwrap_or(""),
            match v.enumeration {
                Some(t) => markdown_text(&format!("{} ({})", v.description, t.listing())),
                None => markdown_text(v.description),
            }
        );
        i = last + 1;
    }
    out
}

/// Text for a Markdown table cell: `|` would end the cell and `<…>` would read as HTML.
fn markdown_text(text: &str) -> String {
    text.replace('|', "\\|")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// `("x", 3)` for `x[3]`, and `("x", 2)` for `x[2,5]` (FMI 2.0's structured name of a
/// two-dimensional element, §2.2.9; the stem and the first index: the elements of such a family
/// share one row too).
fn array_element(name: &str) -> Option<(&str, usize)> {
    let (stem, rest) = name.split_once('[')?;
    let mut indices = rest.strip_suffix(']')?.split(',');
    let first = indices.next()?.parse().ok()?;
    for index in indices {
        index.parse::<usize>().ok()?;
    }
    Some((stem, first))
}

/// The `<Item>` rows of an Enumeration type at `indent` spaces: both standards write an item
/// alike (FMI 2.0 inside `<Enumeration>`, FMI 3.0 inside `<EnumerationType>`).
pub fn write_enumeration_items(w: &mut String, t: &super::settings::EnumType, indent: usize) {
    use std::fmt::Write;
    for item in t.items {
        let _ = writeln!(
            w,
            r#"{:indent$}<Item name="{}" value="{}" description="{}"/>"#,
            "",
            escape(item.name),
            item.value,
            escape(item.description)
        );
    }
}

/// The Enumeration types the variables declare, each once, in the order of their first use.
pub fn enumeration_types(
    variables: &[super::model::Variable],
) -> Vec<&'static super::settings::EnumType> {
    let mut types: Vec<&'static super::settings::EnumType> = Vec::new();
    for t in variables.iter().filter_map(|v| v.enumeration) {
        if !types.iter().any(|known| known.name == t.name) {
            types.push(t);
        }
    }
    types
}
