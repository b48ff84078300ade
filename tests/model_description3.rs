//! The FMI 3.0 modelDescription.xml is generated from the same variable tables as the FMI 2.0
//! one: the committed copies modelDescription/<id>3.xml and the README's FMI 3.0 tables must be
//! current (`make xml` regenerates them), and the two descriptions must agree on identity.

use lario::fmi::{FmiVersion, ModelEntry};
use lario::fmi3::xml::{model_description, variable_table_markdown};
use lario::models;

/// The entries with an FMI 3.0 interface (not the FMI 2.0 variants).
fn registry() -> impl Iterator<Item = &'static ModelEntry> {
    models::registry()
        .iter()
        .filter(|e| e.serves(FmiVersion::Fmi3))
}

#[test]
fn committed_fmi3_model_descriptions_are_current() {
    for entry in registry() {
        let id = entry.info.model_identifier;
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join(format!("modelDescription/{id}3.xml"));
        let committed = std::fs::read_to_string(&path)
            .unwrap_or_else(|e| panic!("{}: {e}; run `make xml`", path.display()));
        assert!(
            committed == model_description(entry).unwrap(),
            "{} is stale: run `make xml` (cargo run -p fmu-build -- --xml-only) and commit it",
            path.display()
        );
    }
}

#[test]
fn the_fmi3_xml_carries_the_fmi2_guid_as_instantiation_token() {
    for entry in registry() {
        let xml = model_description(entry).unwrap();
        let token = entry.guid(FmiVersion::Fmi3);
        assert!(xml.contains(&format!(r#"instantiationToken="{token}""#)));
        // The same hash as the FMI 2.0 GUID where both declare the same variables; ScenarioMPC's
        // FMI 2.0 FMU leaves the ensemble inputs out, so its GUID differs.
        assert_eq!(
            token == entry.guid(FmiVersion::Fmi2),
            entry.info.fmi2_variant.is_none(),
            "{}",
            entry.info.model_identifier
        );
        assert!(xml.contains(r#"fmiVersion="3.0""#));
        assert!(xml.contains(r#"hasEventMode="false""#));
        assert!(xml.contains(r#"providesIntermediateUpdate="false""#));
    }
}

#[test]
fn the_readme_fmi3_variable_tables_are_the_variable_tables() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md");
    let readme = std::fs::read_to_string(&path).expect("README.md");
    for entry in registry() {
        let id = entry.info.model_identifier;
        let (open, close) = (
            format!("<!-- variables3:{id} -->\n"),
            format!("<!-- /variables3:{id} -->"),
        );
        let start = readme
            .find(&open)
            .map(|i| i + open.len())
            .unwrap_or_else(|| panic!("README.md has no {open:?}"));
        let end = readme[start..]
            .find(&close)
            .map(|i| i + start)
            .unwrap_or_else(|| panic!("README.md has no {close:?}"));
        assert!(
            readme[start..end] == variable_table_markdown(entry).unwrap(),
            "the FMI 3.0 {id} table in README.md is stale: run `make xml` and commit it"
        );
    }
}
