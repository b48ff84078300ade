//! modelDescription.xml is generated from the variable tables: the committed copies under
//! modelDescription/ must be current, and fmi-schema must read them back to the same table.

use fmi_schema::fmi2::{Fmi2ModelDescription, ScalarVariableElement};
use lario::fmi::model::VarType;
use lario::fmi::model::{Causality, Initial};
use lario::fmi::xml::variable_table_markdown;
use lario::fmi2::xml::model_description;
use lario::models::registry;

#[test]
fn committed_model_descriptions_are_current() {
    for entry in registry() {
        let id = entry.info.model_identifier;
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join(format!("modelDescription/{id}.xml"));
        let committed = std::fs::read_to_string(&path).unwrap_or_else(|e| {
            panic!(
                "{}: {e}; run `make xml` (cargo run -p fmu-build -- --xml-only)",
                path.display()
            )
        });
        assert!(
            committed == model_description(entry),
            "{} is stale: run `make xml` (cargo run -p fmu-build -- --xml-only) and commit it",
            path.display()
        );
    }
}

#[test]
fn fmi_schema_reads_back_the_same_variables_and_guid() {
    for entry in registry() {
        let xml = model_description(entry);
        let md: Fmi2ModelDescription =
            fmi_schema::deserialize(&xml).expect("fmi-schema parses the XML");
        assert_eq!(md.guid, entry.guid());
        let cs = md.co_simulation.as_ref().expect("a CoSimulation element");
        assert_eq!(cs.model_identifier, entry.info.model_identifier);
        let table = (entry.variables)();
        assert_eq!(md.model_variables.variables.len(), table.len());
        for (parsed, v) in md.model_variables.variables.iter().zip(table) {
            assert_eq!(parsed.name, v.name);
            assert_eq!(parsed.value_reference, v.vr);
            let parsed_type = match &parsed.elem {
                ScalarVariableElement::Real(_) => VarType::Real,
                ScalarVariableElement::Integer(_) => VarType::Integer,
                ScalarVariableElement::Boolean(_) => VarType::Boolean,
                ScalarVariableElement::String => VarType::String,
                // Read and set as an Integer, its items in TypeDefinitions.
                ScalarVariableElement::Enumeration => VarType::Integer,
            };
            assert_eq!(parsed_type, v.var_type(), "{}", v.name);
            assert_eq!(
                matches!(parsed.elem, ScalarVariableElement::Enumeration),
                v.enumeration.is_some(),
                "{}",
                v.name
            );
        }
    }
}

#[test]
fn the_readme_variable_tables_are_the_variable_tables() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md");
    let readme = std::fs::read_to_string(&path).expect("README.md");
    for entry in registry() {
        let id = entry.info.model_identifier;
        let open = format!("<!-- variables:{id} -->\n");
        let close = format!("<!-- /variables:{id} -->");
        let start = readme
            .find(&open)
            .unwrap_or_else(|| panic!("README.md has no {open:?}"))
            + open.len();
        let end = start
            + readme[start..]
                .find(&close)
                .unwrap_or_else(|| panic!("README.md has no {close:?}"));
        assert!(
            readme[start..end] == variable_table_markdown(entry),
            "the {id} table in README.md is stale: run `make xml` and commit it"
        );
    }
}

#[test]
fn every_output_declares_its_dependencies_by_names_of_the_table() {
    for entry in registry() {
        let id = entry.info.model_identifier;
        let table = (entry.variables)();
        let declared = (entry.dependencies)();
        for v in table.iter().filter(|v| v.causality == Causality::Output) {
            let d = declared
                .iter()
                .find(|d| d.output == v.name)
                .unwrap_or_else(|| panic!("{id}: output {} declares no dependencies", v.name));
            for name in d.feedthrough.iter() {
                let known = table.iter().find(|k| k.name == *name);
                assert!(
                    known.is_some_and(|k| k.causality == Causality::Input),
                    "{id}.{}: feedthrough {name} is not an input",
                    v.name
                );
            }
            // FMI 2.0: an initial unknown depends on inputs and on variables with initial exact.
            for name in d.initial.iter() {
                let known = table.iter().find(|k| k.name == *name);
                assert!(
                    known
                        .is_some_and(|k| k.causality == Causality::Input
                            || k.initial() == Some(Initial::Exact)),
                    "{id}.{}: initial dependency {name} is not an input or an exact variable",
                    v.name
                );
            }
        }
    }
}

#[test]
fn the_model_structure_says_no_output_has_direct_feedthrough() {
    for entry in registry() {
        let md: Fmi2ModelDescription =
            fmi_schema::deserialize(&model_description(entry)).expect("fmi-schema parses the XML");
        let outputs = &md.model_structure.outputs.unknowns;
        assert!(!outputs.is_empty());
        for unknown in outputs {
            assert!(
                unknown.dependencies.is_empty(),
                "{}: output {} lists dependencies",
                entry.info.model_identifier,
                unknown.index
            );
        }
        let xml = model_description(entry);
        let outputs_xml = &xml[xml.find("<Outputs>").unwrap()..xml.find("</Outputs>").unwrap()];
        assert_eq!(
            outputs_xml.matches(r#"dependencies="""#).count(),
            outputs.len(),
            "every output says dependencies=\"\""
        );
    }
}

#[test]
fn value_references_are_unique_per_type() {
    for entry in registry() {
        let mut seen = std::collections::HashMap::new();
        for v in (entry.variables)() {
            let key = (format!("{:?}", v.var_type()), v.vr);
            if let Some(other) = seen.insert(key, v.name) {
                panic!(
                    "{}: {} and {} share the {:?} value reference {}",
                    entry.info.model_identifier,
                    other,
                    v.name,
                    v.var_type(),
                    v.vr
                );
            }
        }
    }
}
