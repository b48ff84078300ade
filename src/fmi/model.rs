//! The small trait each model implements, and its variable table: what both standards' layers
//! read, in FMI 2.0's terms (FMI 3.0's view of it is `crate::fmi3::table`).

use std::path::{Path, PathBuf};

use serde::{de::DeserializeOwned, Serialize};

use super::settings::{EnumType, FmuEnum};

/// FMI 2.0 causality of a variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    /// Set by the importer before initialization (fixed) or between steps (tunable).
    Parameter,
    /// Computed from parameters during initialization.
    CalculatedParameter,
    /// Set by the importer at any communication point.
    Input,
    /// Computed by the model.
    Output,
    /// Internal, exposed for inspection.
    Local,
}

/// FMI 2.0 variability of a variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variability {
    /// Changes only before initialization.
    Fixed,
    /// Changes only at communication points, by the importer.
    Tunable,
    /// Changes only at communication points.
    Discrete,
    /// Changes continuously (Real only).
    Continuous,
}

/// FMI 2.0 `initial` attribute.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Initial {
    /// The start value is used as is.
    Exact,
    /// Computed during initialization; no start value.
    Calculated,
}

/// The type of a variable, with its start value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Start {
    /// fmi2Real.
    Real(f64),
    /// fmi2Integer.
    Integer(i32),
    /// fmi2Boolean.
    Boolean(bool),
    /// fmi2String.
    String(&'static str),
    /// A Real without a start value (`initial="calculated"`).
    RealCalculated,
    /// A Boolean without a start value (`initial="calculated"`).
    BooleanCalculated,
    /// An Integer without a start value (`initial="calculated"`).
    IntegerCalculated,
    /// An Enumeration's code (its type is [`Variable::enumeration`]); read and set as an
    /// fmi2Integer (FMI 3.0: fmi3Int64).
    Enumeration(i32),
    /// An Enumeration without a start value (`initial="calculated"`).
    EnumerationCalculated,
}

/// The four FMI 2.0 base types.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VarType {
    /// fmi2Real.
    Real,
    /// fmi2Integer.
    Integer,
    /// fmi2Boolean.
    Boolean,
    /// fmi2String.
    String,
}

impl VarType {
    /// The XML element and C type name.
    pub fn name(self) -> &'static str {
        match self {
            VarType::Real => "Real",
            VarType::Integer => "Integer",
            VarType::Boolean => "Boolean",
            VarType::String => "String",
        }
    }
}

impl Start {
    /// The FMI 2.0 base type it is read and set as (an Enumeration is an Integer).
    pub fn var_type(self) -> VarType {
        match self {
            Start::Real(_) | Start::RealCalculated => VarType::Real,
            Start::Integer(_)
            | Start::IntegerCalculated
            | Start::Enumeration(_)
            | Start::EnumerationCalculated => VarType::Integer,
            Start::Boolean(_) | Start::BooleanCalculated => VarType::Boolean,
            Start::String(_) => VarType::String,
        }
    }
}

/// One row of a model's variable table: everything modelDescription.xml says of a variable,
/// and what the generic layer checks on get/set.
#[derive(Debug, Clone, Copy)]
pub struct Variable {
    /// The name, unique in the model.
    pub name: &'static str,
    /// The value reference, unique per type.
    pub vr: u32,
    /// Causality.
    pub causality: Causality,
    /// Variability.
    pub variability: Variability,
    /// Type and start value.
    pub start: Start,
    /// Unit (declared in UnitDefinitions), Real only.
    pub unit: Option<&'static str>,
    /// Lower bound (Real and Integer), checked by the model at exitInitializationMode.
    pub min: Option<f64>,
    /// Upper bound.
    pub max: Option<f64>,
    /// One line for the XML.
    pub description: &'static str,
    /// A parameter that fixes the structure of the model's problem (its sizes). FMI 2.0 has no
    /// word for it and declares a plain parameter; FMI 3.0 declares
    /// `causality="structuralParameter"`, settable only in Configuration Mode.
    pub structural: bool,
    /// The Enumeration type of an Enumeration variable ([`Start::Enumeration`]), `None` for
    /// every other.
    pub enumeration: Option<&'static EnumType>,
}

impl Variable {
    /// The `initial` attribute the XML carries: parameters and inputs are exact (inputs carry
    /// none); outputs and calculated parameters without a start value are calculated.
    pub fn initial(&self) -> Option<Initial> {
        match (self.causality, self.start) {
            (Causality::Input, _) => None,
            (
                _,
                Start::RealCalculated
                | Start::BooleanCalculated
                | Start::IntegerCalculated
                | Start::EnumerationCalculated,
            ) => Some(Initial::Calculated),
            _ => Some(Initial::Exact),
        }
    }

    /// The FMI 2.0 base type it is read and set as (an Enumeration is an Integer).
    pub fn var_type(&self) -> VarType {
        self.start.var_type()
    }

    /// Whether it has a start value (inputs and `initial="exact"` variables).
    pub fn has_start(&self) -> bool {
        !matches!(
            self.start,
            Start::RealCalculated
                | Start::BooleanCalculated
                | Start::IntegerCalculated
                | Start::EnumerationCalculated
        )
    }

    /// The XML element of its type: `Real`, `Integer`, `Boolean`, `String` or `Enumeration`.
    pub fn type_element(&self) -> &'static str {
        match self.enumeration {
            Some(_) => "Enumeration",
            None => self.var_type().name(),
        }
    }

    /// Checks a value set for it: an Enumeration's must be one of its items' (the error names
    /// the variable, the value and the items); any other Integer is taken as it is.
    pub fn check_code(&self, value: i32) -> Result<(), String> {
        match self.enumeration {
            Some(t) if t.item(value).is_none() => Err(format!(
                "{} = {value} is not an item of its Enumeration {}: {}",
                self.name,
                t.name,
                t.listing()
            )),
            _ => Ok(()),
        }
    }
}

/// Builds a [`Variable`] row concisely.
pub const fn var(
    name: &'static str,
    vr: u32,
    causality: Causality,
    variability: Variability,
    start: Start,
    unit: Option<&'static str>,
    description: &'static str,
) -> Variable {
    Variable {
        name,
        vr,
        causality,
        variability,
        start,
        unit,
        min: None,
        max: None,
        description,
        structural: false,
        enumeration: None,
    }
}

/// Builds an Enumeration output row of type `E` (no start value).
pub const fn enumeration_output<E: FmuEnum>(
    name: &'static str,
    vr: u32,
    description: &'static str,
) -> Variable {
    Variable {
        enumeration: Some(E::TYPE),
        ..var(
            name,
            vr,
            Causality::Output,
            Variability::Discrete,
            Start::EnumerationCalculated,
            None,
            description,
        )
    }
}

impl Variable {
    /// The same row with bounds.
    pub const fn bounded(mut self, min: f64, max: f64) -> Variable {
        self.min = Some(min);
        self.max = Some(max);
        self
    }

    /// The same row marked as a structural parameter ([`Variable::structural`]).
    pub const fn structural(mut self) -> Variable {
        self.structural = true;
        self
    }
}

/// The model's static description: identity and defaults for the XML.
#[derive(Debug, Clone, Copy)]
pub struct ModelInfo {
    /// `modelIdentifier`: a C identifier, the stem of the `.so`.
    pub model_identifier: &'static str,
    /// `modelName` and the FMU's description.
    pub description: &'static str,
    /// `DefaultExperiment`: step size \[s\].
    pub default_step_s: f64,
    /// `DefaultExperiment`: stop time \[s\].
    pub default_stop_s: f64,
    /// `canHandleVariableCommunicationStepSize`: whether consecutive doSteps may have
    /// different sizes (each size still subject to the model's own rule, checked in
    /// [`FmuModel::do_step`]).
    pub variable_step: bool,
    /// The model's FMI 2.0 variant, for a model whose FMI 2.0 FMU leaves out its largest
    /// families of scalars ([`Fmi2Variant`]); `None` for a model with one FMI 2.0 FMU.
    pub fmi2_variant: Option<Fmi2Variant>,
}

/// An FMI 2.0 variant of a model. FMI 2.0 has no arrays: a family that FMI 3.0 declares as one
/// array variable (`x[i]`, `x[i,j]`) is one ScalarVariable per element there, and importers
/// that list or log every variable at every step (fmusim's `--log-fmi-calls`, GUIs) cannot cope
/// with thousands of them. The model's own FMI 2.0 FMU therefore leaves the `families` out,
/// and this variant, an FMU of its own with its own `modelIdentifier` (the same library under
/// that name) and GUID, declares every variable, with the same value references. FMI 3.0 has
/// one FMU with every variable (the families are arrays there).
#[derive(Debug, Clone, Copy)]
pub struct Fmi2Variant {
    /// Its `modelIdentifier` (and `modelName`): the stem of its `.so` and of its FMU.
    pub model_identifier: &'static str,
    /// Its description.
    pub description: &'static str,
    /// The stems of the families only it declares (`x` for the rows `x[…]`).
    pub families: &'static [&'static str],
}

impl Fmi2Variant {
    /// Whether `v` is an element of one of its families.
    pub fn holds(&self, v: &Variable) -> bool {
        v.name
            .split_once('[')
            .is_some_and(|(stem, _)| self.families.contains(&stem))
    }
}

/// What one output depends on, for ModelStructure: by variable name, so the table's order
/// can change without touching it.
#[derive(Debug, Clone, PartialEq)]
pub struct Dependencies {
    /// The output.
    pub output: &'static str,
    /// The inputs whose value set at a communication point changes this output at that same
    /// point (direct feedthrough). Empty for a co-simulation output computed only by
    /// fmi2DoStep, which is what `dependencies=""` declares.
    pub feedthrough: Vec<&'static str>,
    /// The knowns it is computed from in Initialization Mode: inputs and parameters with
    /// `initial="exact"`. Empty when its initial value is a constant.
    pub initial: Vec<&'static str>,
}

/// Where the model can read its bundled files, from the importer's `fmuResourceLocation`.
#[derive(Debug, Clone, Default)]
pub struct Resources {
    /// The decoded `resources/` folder, if the importer gave one.
    pub dir: Option<PathBuf>,
}

impl Resources {
    /// The path of a bundled file, or an error that says why there is none: `name` must lie
    /// inside `resources/` ([`super::files::confine`]); `parameter` is the String parameter
    /// that named it, for the message.
    pub fn file(&self, parameter: &str, name: &str) -> Result<PathBuf, String> {
        match &self.dir {
            Some(dir) => super::files::confine(dir, parameter, name),
            None => Err(format!(
                "parameter {parameter}: no resource location was given, so {} cannot be read",
                crate::text::echo(name)
            )),
        }
    }

    /// The text of a bundled regular file named by `parameter` ([`Resources::file`],
    /// [`super::files::read_regular_text`]), with its resolved path for messages.
    pub fn read_text(&self, parameter: &str, name: &str) -> Result<(PathBuf, String), String> {
        let path = self.file(parameter, name)?;
        let text = super::files::read_regular_text(&path, parameter)?;
        Ok((path, text))
    }

    /// The resources folder, if any.
    pub fn dir(&self) -> Option<&Path> {
        self.dir.as_deref()
    }
}

/// Lets a model write to the importer's log.
pub trait Log {
    /// An event-level message (category logEvents), shown when debug logging is on.
    fn event(&mut self, message: &str);
    /// A warning (category logStatusWarning).
    fn warning(&mut self, message: &str);
}

/// What a successful step reports.
#[derive(Debug, Clone, PartialEq)]
pub enum StepOutcome {
    /// fmi2OK.
    Ok,
    /// fmi2Warning, with what went wrong; the simulation may continue.
    Warning(String),
}

/// What each model implements. The generic layer checks value references, types, causality,
/// variability and the call sequence before calling these, so a model only handles its own
/// values and physics. Errors are plain messages that name what is wrong; the layer logs them
/// and returns fmi2Error.
pub trait FmuModel: Clone + Serialize + DeserializeOwned + Send + 'static {
    /// Identity and defaults.
    const INFO: ModelInfo;

    /// The variable table: the one source of truth for the XML and the checks.
    fn variables() -> &'static [Variable];

    /// A fresh instance with its start values. `Resources` may be read here or later.
    fn instantiate(resources: &Resources) -> Result<Self, String>;

    /// Reads a Real by value reference (the layer has checked that it exists and is Real).
    fn get_real(&self, vr: u32) -> f64;
    /// Writes a Real (checked to exist, be Real, settable now, and finite).
    fn set_real(&mut self, vr: u32, value: f64);
    /// Reads an Integer.
    fn get_integer(&self, _vr: u32) -> i32 {
        0
    }
    /// Writes an Integer.
    fn set_integer(&mut self, _vr: u32, _value: i32) {}
    /// Reads a Boolean.
    fn get_boolean(&self, _vr: u32) -> bool {
        false
    }
    /// Writes a Boolean.
    fn set_boolean(&mut self, _vr: u32, _value: bool) {}
    /// Reads a String.
    fn get_string(&self, _vr: u32) -> String {
        String::new()
    }
    /// Writes a String.
    fn set_string(&mut self, _vr: u32, _value: &str) {}

    /// The dependencies of every output. An output left out is declared as depending on every
    /// known (no `dependencies` attribute), which is never wrong but hides the structure.
    fn dependencies() -> Vec<Dependencies> {
        Vec::new()
    }

    /// Validates the parameters (naming the bad one), reads the resources and computes the
    /// initial unknowns from the parameters and inputs set so far, with `start_time_s` the
    /// experiment's start. The layer calls it in Initialization Mode before a getter whenever a
    /// value was set since its last call, so the getter reads what the instance would start
    /// from, and in fmi2ExitInitializationMode unless that is already so. An error fails that
    /// getter or fmi2ExitInitializationMode with the message.
    fn initial_outputs(
        &mut self,
        start_time_s: f64,
        resources: &Resources,
        log: &mut dyn Log,
    ) -> Result<(), String>;

    /// The experiment's stop time \[s\] as the importer gave it (fmi2SetupExperiment's
    /// `stopTime` when `stopTimeDefined`, fmi3EnterInitializationMode's likewise), `None` when
    /// it gave none. The layer passes it before every [`FmuModel::initial_outputs`]; the
    /// default ignores it.
    fn set_stop_time(&mut self, _stop_time_s: Option<f64>) {}

    /// Tells a new, reset or deserialized instance whether the interface it was made through
    /// declares the families of [`ModelInfo::fmi2_variant`] (FMI 3.0 and the FMI 2.0 variant
    /// do; the model's own FMI 2.0 FMU does not), so that it can refuse at initialization, with a
    /// message naming the variant, a setting that reads them. The default ignores it.
    fn set_variant_families(&mut self, _declared: bool) {}

    /// Called by fmi2ExitInitializationMode after [`FmuModel::initial_outputs`]: whatever
    /// must happen only once, when initialization ends.
    fn exit_initialization(
        &mut self,
        _resources: &Resources,
        _log: &mut dyn Log,
    ) -> Result<(), String> {
        Ok(())
    }

    /// Advances from `time_s` by `step_s` > 0.
    fn do_step(
        &mut self,
        time_s: f64,
        step_s: f64,
        log: &mut dyn Log,
    ) -> Result<StepOutcome, String>;

    /// Checks an initialized model that was restored from an FMU state (fmi2SetFMUstate) or
    /// read back from bytes (fmi2DeSerializeFMUstate), whose fields are as untrusted as any
    /// input. The layer has already checked the declared bounds of the parameters
    /// ([`super::bounds::check_declared_bounds`]); this checks what the table cannot say: the
    /// relations between parameters and the model's own state (sizes, finiteness). The
    /// default accepts everything, for a model whose every field is a bounded parameter.
    fn check_restored(&self) -> Result<(), String> {
        Ok(())
    }
}
