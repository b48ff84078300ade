//! modelDescription.xml is generated from the variable tables: the committed copies under
//! modelDescription/ must be current, and fmi-schema must read them back to the same table.

use fmi_schema::fmi2::{Fmi2ModelDescription, ScalarVariableElement};
use lario::fmi::model::VarType;
use lario::fmi::model::{Causality, Initial};
use lario::fmi::xml::variable_table_markdown;
use lario::fmi::{FmiVersion, Interface};
use lario::fmi2::xml::model_description;
use lario::models::{by_identifier, registry};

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
        assert_eq!(md.guid, entry.guid(FmiVersion::Fmi2));
        let cs = md.co_simulation.as_ref().expect("a CoSimulation element");
        assert_eq!(cs.model_identifier, entry.info.model_identifier);
        let table = entry.variables_for(FmiVersion::Fmi2);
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

/// Issue 28.12: FMI 2.0 has no arrays, and importers that list or log every variable at every
/// step (fmusim's `--log-fmi-calls`) never finished on 2,558 ScalarVariables. The FMI 2.0
/// ScenarioMPC leaves out the ensemble family (2,400 `ensemble[m,h]`, 50 `ensemble_weights[m]`)
/// and stays small; ScenarioMPCEnsemble, its FMI 2.0 variant, has every variable; both keep
/// every value reference; FMI 3.0 keeps its arrays.
#[test]
fn the_fmi2_scenario_mpc_is_small_and_its_variant_has_the_ensemble() {
    let own = by_identifier("ScenarioMPC").unwrap();
    let variant = by_identifier("ScenarioMPCEnsemble").unwrap();
    assert_eq!(own.interface, Interface::Own);
    assert_eq!(variant.interface, Interface::Fmi2Variant);
    assert_eq!(variant.model, "ScenarioMPC");
    let parse = |entry: &'static lario::fmi::ModelEntry| -> Fmi2ModelDescription {
        fmi_schema::deserialize(&model_description(entry)).expect("fmi-schema parses the XML")
    };
    let (small, full) = (parse(own), parse(variant));
    let small_vars = &small.model_variables.variables;
    let full_vars = &full.model_variables.variables;
    assert!(
        small_vars.len() <= 200,
        "{} ScalarVariables",
        small_vars.len()
    );
    assert!(
        small_vars
            .iter()
            .all(|v| !v.name.starts_with("ensemble[") && !v.name.starts_with("ensemble_weights[")),
        "the FMI 2.0 ScenarioMPC declares an ensemble input"
    );
    // It keeps the forecast, the ensemble's parameters and the strategy that names the variant.
    for name in [
        "forecast[48]",
        "ensemble_members",
        "ensemble_augment",
        "strategy",
    ] {
        assert!(small_vars.iter().any(|v| v.name == name), "{name}");
    }
    let ensemble = full_vars
        .iter()
        .filter(|v| v.name.starts_with("ensemble["))
        .count();
    let weights = full_vars
        .iter()
        .filter(|v| v.name.starts_with("ensemble_weights["))
        .count();
    assert_eq!((ensemble, weights), (2400, 50));
    assert_eq!(full_vars.len(), small_vars.len() + 2450);
    assert_eq!(full_vars.len(), (own.variables)().len());
    // Every variable the small one declares, the variant declares alike.
    for v in small_vars {
        let twin = full_vars.iter().find(|w| w.name == v.name).unwrap();
        assert_eq!(twin.value_reference, v.value_reference, "{}", v.name);
    }
    assert_eq!(
        full.co_simulation.as_ref().unwrap().model_identifier,
        "ScenarioMPCEnsemble"
    );
    assert_eq!(full.model_name, "ScenarioMPCEnsemble");
    // Three interfaces, three identities; the variant has no FMI 3.0 one.
    let guids = [
        own.guid(FmiVersion::Fmi2),
        variant.guid(FmiVersion::Fmi2),
        own.guid(FmiVersion::Fmi3),
    ];
    assert!(guids[0] != guids[1] && guids[1] != guids[2] && guids[0] != guids[2]);
    assert!(own.serves(FmiVersion::Fmi3) && !variant.serves(FmiVersion::Fmi3));
    // The ModelStructure of the small one lists only its own indices.
    let xml = model_description(own);
    let count = small_vars.len();
    for list in xml.split(r#"dependencies=""#).skip(1) {
        let list = &list[..list.find('"').unwrap()];
        for index in list.split_whitespace() {
            let index: usize = index.parse().unwrap();
            assert!((1..=count).contains(&index), "index {index} of {count}");
        }
    }
}
