//! modelDescription.xml is generated from the variable tables: the committed copies under
//! modelDescription/ must be current, and fmi-schema must read them back to the same table.

use fmi_schema::fmi2::{Fmi2ModelDescription, ScalarVariableElement};
use lario::fmi2::model::VarType;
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
                _ => panic!("unexpected element for {}", v.name),
            };
            assert_eq!(parsed_type, v.var_type(), "{}", v.name);
        }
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
