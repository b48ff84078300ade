//! One FMU instance, whichever standard made it: the call-sequence state machine, the model
//! behind a small dynamic interface, and the library's list of models ([`ModelEntry`]).

use std::ffi::CString;

use super::logging::Logger;
use super::model::{
    Dependencies, Fmi2Variant, FmuModel, Log, ModelInfo, Resources, StepOutcome, VarType, Variable,
};
use super::Status;

/// The standard an instance was made through: it names the states in messages and picks the
/// rules that differ (structural parameters exist in FMI 3.0 only).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FmiVersion {
    /// FMI 2.0 (`fmi2Instantiate`).
    Fmi2,
    /// FMI 3.0 (`fmi3InstantiateCoSimulation`).
    Fmi3,
}

/// The states of the co-simulation state machine that a synchronous slave can be in, for both
/// standards (FMI 3.0's Step Mode is `StepComplete`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum State {
    /// After fmi2Instantiate or fmi2Reset.
    Instantiated,
    /// Between fmi2EnterInitializationMode and fmi2ExitInitializationMode.
    InitializationMode,
    /// Initialized, ready for a step.
    StepComplete,
    /// A step failed with Discard (lario never returns Discard, kept for the table).
    StepFailed,
    /// After fmi2Terminate.
    Terminated,
    /// After a function returned fmi2Error.
    Error,
    /// After a function returned fmi2Fatal.
    Fatal,
    /// FMI 3.0 only: between fmi3EnterConfigurationMode and fmi3ExitConfigurationMode, where
    /// structural parameters are set (the FMI 2.0 layer never enters it).
    ConfigurationMode,
}

impl State {
    /// The standard's name of the state, for messages.
    pub fn name(self, version: FmiVersion) -> &'static str {
        match version {
            FmiVersion::Fmi2 => match self {
                State::Instantiated => "instantiated",
                State::InitializationMode => "initializationMode",
                State::StepComplete => "stepComplete",
                State::StepFailed => "stepFailed",
                State::Terminated => "terminated",
                State::Error => "error",
                State::Fatal => "fatal",
                State::ConfigurationMode => "configurationMode",
            },
            FmiVersion::Fmi3 => match self {
                State::Instantiated => "Instantiated",
                State::ConfigurationMode => "Configuration Mode",
                State::InitializationMode => "Initialization Mode",
                State::StepComplete | State::StepFailed => "Step Mode",
                State::Terminated => "Terminated",
                State::Error => "Error",
                State::Fatal => "Fatal",
            },
        }
    }

    pub(super) fn code(self) -> u8 {
        self as u8
    }

    pub(super) fn from_code(code: u8) -> Option<State> {
        [
            State::Instantiated,
            State::InitializationMode,
            State::StepComplete,
            State::StepFailed,
            State::Terminated,
            State::Error,
            State::Fatal,
            State::ConfigurationMode,
        ]
        .get(code as usize)
        .copied()
    }
}

/// The model seen by the generic layer, with its type erased so one library serves every model.
pub trait DynModel: Send {
    /// See [`FmuModel::get_real`].
    fn get_real(&self, vr: u32) -> f64;
    /// See [`FmuModel::set_real`].
    fn set_real(&mut self, vr: u32, value: f64);
    /// See [`FmuModel::get_integer`].
    fn get_integer(&self, vr: u32) -> i32;
    /// See [`FmuModel::set_integer`].
    fn set_integer(&mut self, vr: u32, value: i32);
    /// See [`FmuModel::get_boolean`].
    fn get_boolean(&self, vr: u32) -> bool;
    /// See [`FmuModel::set_boolean`].
    fn set_boolean(&mut self, vr: u32, value: bool);
    /// See [`FmuModel::get_string`].
    fn get_string(&self, vr: u32) -> String;
    /// See [`FmuModel::set_string`].
    fn set_string(&mut self, vr: u32, value: &str);
    /// See [`FmuModel::initial_outputs`].
    fn initial_outputs(
        &mut self,
        start_time_s: f64,
        resources: &Resources,
        log: &mut dyn Log,
    ) -> Result<(), String>;
    /// See [`FmuModel::set_stop_time`].
    fn set_stop_time(&mut self, stop_time_s: Option<f64>);
    /// See [`FmuModel::set_variant_families`].
    fn set_variant_families(&mut self, declared: bool);
    /// See [`FmuModel::exit_initialization`].
    fn exit_initialization(
        &mut self,
        resources: &Resources,
        log: &mut dyn Log,
    ) -> Result<(), String>;
    /// See [`FmuModel::do_step`].
    fn do_step(
        &mut self,
        time_s: f64,
        step_s: f64,
        log: &mut dyn Log,
    ) -> Result<StepOutcome, String>;
    /// See [`FmuModel::check_restored`].
    fn check_restored(&self) -> Result<(), String>;
    /// A deep copy, for fmi2GetFMUstate and fmi3GetFMUState.
    fn clone_box(&self) -> Box<dyn DynModel>;
    /// The model's bytes, for fmi2SerializeFMUstate and fmi3SerializeFMUState.
    fn to_bytes(&self) -> Result<Vec<u8>, String>;
}

impl<M: FmuModel> DynModel for M {
    fn get_real(&self, vr: u32) -> f64 {
        FmuModel::get_real(self, vr)
    }
    fn set_real(&mut self, vr: u32, value: f64) {
        FmuModel::set_real(self, vr, value)
    }
    fn get_integer(&self, vr: u32) -> i32 {
        FmuModel::get_integer(self, vr)
    }
    fn set_integer(&mut self, vr: u32, value: i32) {
        FmuModel::set_integer(self, vr, value)
    }
    fn get_boolean(&self, vr: u32) -> bool {
        FmuModel::get_boolean(self, vr)
    }
    fn set_boolean(&mut self, vr: u32, value: bool) {
        FmuModel::set_boolean(self, vr, value)
    }
    fn get_string(&self, vr: u32) -> String {
        FmuModel::get_string(self, vr)
    }
    fn set_string(&mut self, vr: u32, value: &str) {
        FmuModel::set_string(self, vr, value)
    }
    fn initial_outputs(
        &mut self,
        start_time_s: f64,
        resources: &Resources,
        log: &mut dyn Log,
    ) -> Result<(), String> {
        FmuModel::initial_outputs(self, start_time_s, resources, log)
    }
    fn set_stop_time(&mut self, stop_time_s: Option<f64>) {
        FmuModel::set_stop_time(self, stop_time_s)
    }
    fn set_variant_families(&mut self, declared: bool) {
        FmuModel::set_variant_families(self, declared)
    }
    fn exit_initialization(
        &mut self,
        resources: &Resources,
        log: &mut dyn Log,
    ) -> Result<(), String> {
        FmuModel::exit_initialization(self, resources, log)
    }
    fn do_step(
        &mut self,
        time_s: f64,
        step_s: f64,
        log: &mut dyn Log,
    ) -> Result<StepOutcome, String> {
        FmuModel::do_step(self, time_s, step_s, log)
    }
    fn check_restored(&self) -> Result<(), String> {
        FmuModel::check_restored(self)
    }
    fn clone_box(&self) -> Box<dyn DynModel> {
        Box::new(self.clone())
    }
    fn to_bytes(&self) -> Result<Vec<u8>, String> {
        postcard::to_allocvec(self).map_err(|e| format!("cannot serialize the model state: {e}"))
    }
}

/// A new model behind the dynamic interface, or why there is none.
pub type BoxedModel = Result<Box<dyn DynModel>, String>;

/// Which interface of a model an entry is ([`ModelInfo::fmi2_variant`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Interface {
    /// The model's own FMUs: FMI 3.0 with every variable; FMI 2.0 with every variable but the
    /// families of its FMI 2.0 variant, if it has one.
    Own,
    /// The model's FMI 2.0 variant: FMI 2.0 only, every variable, under the variant's
    /// identifier.
    Fmi2Variant,
}

/// A model as the library knows it, through one interface: its description, its variables and
/// how to make one.
pub struct ModelEntry {
    /// Identity and defaults (the variant's identifier and description for
    /// [`Interface::Fmi2Variant`]).
    pub info: ModelInfo,
    /// Which of the model's interfaces this is.
    pub interface: Interface,
    /// The model's own identifier (`info.model_identifier` of its [`Interface::Own`] entry),
    /// for what every interface of a model shares, such as its resources.
    pub model: &'static str,
    /// The model's variable table, every row (FMI 3.0's view is derived from it); each
    /// standard's rows are [`ModelEntry::variables_for`].
    pub variables: fn() -> &'static [Variable],
    /// What each output depends on.
    pub dependencies: fn() -> Vec<Dependencies>,
    /// A fresh instance, not yet told its interface ([`ModelEntry::new_model`] does both).
    pub instantiate: fn(&Resources) -> BoxedModel,
    /// An instance from [`DynModel::to_bytes`] ([`ModelEntry::model_from_bytes`] also tells it
    /// its interface).
    pub from_bytes: fn(&[u8]) -> BoxedModel,
    /// The FMI 2.0 rows, when they are not every row (the own interface of a model with an FMI
    /// 2.0 variant), made once.
    fmi2_rows: std::sync::OnceLock<Vec<Variable>>,
    /// The FMI 2.0 GUID and the FMI 3.0 instantiation token, hashed once: instantiate,
    /// GetFMUstate and SetFMUstate all ask for them.
    guid2: std::sync::OnceLock<String>,
    guid3: std::sync::OnceLock<String>,
}

impl ModelEntry {
    /// The own entry of model type `M` ([`Interface::Own`]).
    pub const fn of<M: FmuModel>() -> ModelEntry {
        Self::entry::<M>(M::INFO, Interface::Own)
    }

    /// The entry of the FMI 2.0 variant of model type `M` ([`Interface::Fmi2Variant`]); `M`
    /// must declare one (a model without is refused when the list of models is compiled).
    pub const fn fmi2_variant_of<M: FmuModel>() -> ModelEntry {
        let Some(variant) = M::INFO.fmi2_variant else {
            panic!(
                "fmi2_variant_of: the model declares no FMI 2.0 variant (ModelInfo::fmi2_variant)"
            );
        };
        let info = ModelInfo {
            model_identifier: variant.model_identifier,
            description: variant.description,
            ..M::INFO
        };
        Self::entry::<M>(info, Interface::Fmi2Variant)
    }

    /// An entry of model type `M` under `info` and `interface`: the model's own functions,
    /// nothing hashed yet.
    const fn entry<M: FmuModel>(info: ModelInfo, interface: Interface) -> ModelEntry {
        ModelEntry {
            info,
            interface,
            model: M::INFO.model_identifier,
            variables: M::variables,
            dependencies: M::dependencies,
            instantiate: instantiate_boxed::<M>,
            from_bytes: from_bytes_boxed::<M>,
            fmi2_rows: std::sync::OnceLock::new(),
            guid2: std::sync::OnceLock::new(),
            guid3: std::sync::OnceLock::new(),
        }
    }

    /// The FMI 2.0 variant whose families this entry's FMI 2.0 interface leaves out: the own
    /// entry's, if the model has one.
    pub fn left_out_in_fmi2(&self) -> Option<&Fmi2Variant> {
        match self.interface {
            Interface::Own => self.info.fmi2_variant.as_ref(),
            Interface::Fmi2Variant => None,
        }
    }

    /// Whether an importer of `version` may instantiate it (the FMI 2.0 variant is FMI 2.0's
    /// only).
    pub fn serves(&self, version: FmiVersion) -> bool {
        version == FmiVersion::Fmi2 || self.interface == Interface::Own
    }

    /// The rows `version`'s interface declares: every row, but in the own FMI 2.0 interface of
    /// a model with an FMI 2.0 variant, none of the variant's families.
    pub fn variables_for(&'static self, version: FmiVersion) -> &'static [Variable] {
        match (version, self.left_out_in_fmi2()) {
            (FmiVersion::Fmi2, Some(variant)) => self
                .fmi2_rows
                .get_or_init(|| {
                    (self.variables)()
                        .iter()
                        .filter(|v| !variant.holds(v))
                        .copied()
                        .collect()
                })
                .as_slice(),
            _ => (self.variables)(),
        }
    }

    /// Whether `version`'s interface declares the families of the model's FMI 2.0 variant
    /// (what [`FmuModel::set_variant_families`] is told).
    pub fn declares_variant_families(&self, version: FmiVersion) -> bool {
        !(version == FmiVersion::Fmi2 && self.left_out_in_fmi2().is_some())
    }

    /// A fresh instance for an importer of `version`, told its interface.
    pub fn new_model(&self, version: FmiVersion, resources: &Resources) -> BoxedModel {
        let mut model = (self.instantiate)(resources)?;
        model.set_variant_families(self.declares_variant_families(version));
        Ok(model)
    }

    /// An instance from [`DynModel::to_bytes`] for an importer of `version`, told its
    /// interface (the bytes do not say it).
    pub fn model_from_bytes(&self, version: FmiVersion, bytes: &[u8]) -> BoxedModel {
        let mut model = (self.from_bytes)(bytes)?;
        model.set_variant_families(self.declares_variant_families(version));
        Ok(model)
    }

    /// The GUID of `version`'s interface (FMI 3.0: the instantiation token): a hash of
    /// everything its modelDescription.xml says, so that it changes whenever the interface
    /// does and an FMU built from an older table is refused. A model without an FMI 2.0
    /// variant has the same in both standards.
    pub fn guid(&'static self, version: FmiVersion) -> String {
        let cell = match version {
            FmiVersion::Fmi2 => &self.guid2,
            FmiVersion::Fmi3 => &self.guid3,
        };
        cell.get_or_init(|| self.hash_guid(self.variables_for(version)))
            .clone()
    }

    fn hash_guid(&self, variables: &[Variable]) -> String {
        let mut text = format!(
            "{}|{}|{}|{}|{}|{}",
            self.info.model_identifier,
            self.info.description,
            self.info.default_step_s,
            self.info.default_stop_s,
            self.info.variable_step,
            env!("CARGO_PKG_VERSION")
        );
        for v in variables {
            text.push_str(&format!("|{v:?}"));
        }
        for d in (self.dependencies)() {
            text.push_str(&format!("|{d:?}"));
        }
        let high = fnv1a64(text.as_bytes(), 0xcbf2_9ce4_8422_2325);
        let low = fnv1a64(text.as_bytes(), 0x8422_2325_cbf2_9ce4);
        format!(
            "{{{:08x}-{:04x}-{:04x}-{:04x}-{:012x}}}",
            high >> 32,
            (high >> 16) & 0xffff,
            high & 0xffff,
            low >> 48,
            low & 0xffff_ffff_ffff
        )
    }

    /// The variable of `version`'s interface with value reference `vr` of type `var_type`.
    pub fn variable(
        &'static self,
        version: FmiVersion,
        vr: u32,
        var_type: VarType,
    ) -> Option<&'static Variable> {
        self.variables_for(version)
            .iter()
            .find(|v| v.vr == vr && v.var_type() == var_type)
    }
}

fn instantiate_boxed<M: FmuModel>(resources: &Resources) -> BoxedModel {
    M::instantiate(resources).map(|m| Box::new(m) as Box<dyn DynModel>)
}

fn from_bytes_boxed<M: FmuModel>(bytes: &[u8]) -> BoxedModel {
    postcard::from_bytes::<M>(bytes)
        .map(|m| Box::new(m) as Box<dyn DynModel>)
        .map_err(|e| format!("the model state does not decode: {e}"))
}

/// FNV-1a, 64 bit, from a given offset basis.
pub fn fnv1a64(bytes: &[u8], basis: u64) -> u64 {
    bytes.iter().fold(basis, |hash, b| {
        (hash ^ u64::from(*b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// One live instance; `fmi2Component` points at it, and `fmi3Instance` at the FMI 3.0 layer's
/// wrapper of it.
pub struct Instance {
    /// The standard it was made through.
    pub version: FmiVersion,
    /// The instance name given at instantiation.
    pub name: String,
    /// The importer's logger.
    pub logger: Logger,
    /// The model's entry.
    pub entry: &'static ModelEntry,
    /// The decoded resources folder.
    pub resources: Resources,
    /// The call-sequence state.
    pub state: State,
    /// The model.
    pub model: Box<dyn DynModel>,
    /// The experiment: start time \[s\], stop time if defined \[s\].
    pub start_time: f64,
    /// Stop time from fmi2SetupExperiment, if defined.
    pub stop_time: Option<f64>,
    /// The current communication point \[s\].
    pub time: f64,
    /// Strings handed out by fmi2GetString or fmi3GetString, kept alive until the next call.
    pub string_buffer: Vec<CString>,
    /// Whether the model's initial outputs reflect every value set so far (Initialization
    /// Mode getters recompute them when not).
    pub initial_outputs_current: bool,
}

impl Instance {
    /// The rows of the interface it was made through ([`ModelEntry::variables_for`]).
    pub fn variables(&self) -> &'static [Variable] {
        self.entry.variables_for(self.version)
    }

    /// Calls the model's [`FmuModel::initial_outputs`] unless they already reflect every value
    /// set.
    pub fn refresh_initial_outputs(&mut self) -> Result<(), String> {
        if self.initial_outputs_current {
            return Ok(());
        }
        let mut log = Instance::model_log(&self.logger);
        self.model.set_stop_time(self.stop_time);
        self.model
            .initial_outputs(self.start_time, &self.resources, &mut log)?;
        self.initial_outputs_current = true;
        Ok(())
    }

    /// A model-facing log that writes through this instance's logger.
    pub fn model_log(logger: &Logger) -> InstanceLog<'_> {
        InstanceLog { logger }
    }
}

/// The [`Log`] a model writes to.
pub struct InstanceLog<'a> {
    logger: &'a Logger,
}

impl Log for InstanceLog<'_> {
    fn event(&mut self, message: &str) {
        self.logger.log(Status::Ok, "logEvents", message);
    }
    fn warning(&mut self, message: &str) {
        self.logger
            .log(Status::Warning, "logStatusWarning", message);
    }
}
