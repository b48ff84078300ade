//! One FMU instance: the call-sequence state machine, the model behind a small dynamic
//! interface, and the FMU state (snapshot, serialization).

use std::ffi::CString;

use super::logging::Logger;
use super::model::{Dependencies, FmuModel, Log, ModelInfo, Resources, StepOutcome, Variable};
use super::types::*;

/// The states of the FMI 2.0 co-simulation state machine that a synchronous slave can be in.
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
    pub fn name(self) -> &'static str {
        match self {
            State::Instantiated => "instantiated",
            State::InitializationMode => "initializationMode",
            State::StepComplete => "stepComplete",
            State::StepFailed => "stepFailed",
            State::Terminated => "terminated",
            State::Error => "error",
            State::Fatal => "fatal",
            State::ConfigurationMode => "configurationMode",
        }
    }

    fn code(self) -> u8 {
        self as u8
    }

    fn from_code(code: u8) -> Option<State> {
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
    /// A deep copy, for fmi2GetFMUstate.
    fn clone_box(&self) -> Box<dyn DynModel>;
    /// The model's bytes, for fmi2SerializeFMUstate.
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

/// A model as the library knows it: its description, its variables and how to make one.
pub struct ModelEntry {
    /// Identity and defaults.
    pub info: ModelInfo,
    /// The variable table.
    pub variables: fn() -> &'static [Variable],
    /// What each output depends on.
    pub dependencies: fn() -> Vec<Dependencies>,
    /// A fresh instance.
    pub instantiate: fn(&Resources) -> BoxedModel,
    /// An instance from [`DynModel::to_bytes`].
    pub from_bytes: fn(&[u8]) -> BoxedModel,
    /// The GUID, hashed once: instantiate, GetFMUstate and SetFMUstate all ask for it.
    guid: std::sync::OnceLock<String>,
}

impl ModelEntry {
    /// The entry of model type `M`.
    pub const fn of<M: FmuModel>() -> ModelEntry {
        ModelEntry {
            info: M::INFO,
            variables: M::variables,
            dependencies: M::dependencies,
            instantiate: instantiate_boxed::<M>,
            from_bytes: from_bytes_boxed::<M>,
            guid: std::sync::OnceLock::new(),
        }
    }

    /// The GUID: a hash of everything modelDescription.xml says, so that it changes whenever
    /// the interface does and an FMU built from an older table is refused.
    pub fn guid(&self) -> String {
        self.guid.get_or_init(|| self.hash_guid()).clone()
    }

    fn hash_guid(&self) -> String {
        let mut text = format!(
            "{}|{}|{}|{}|{}|{}",
            self.info.model_identifier,
            self.info.description,
            self.info.default_step_s,
            self.info.default_stop_s,
            self.info.variable_step,
            env!("CARGO_PKG_VERSION")
        );
        for v in (self.variables)() {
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

    /// The variable with value reference `vr` of type `var_type`.
    pub fn variable(&self, vr: u32, var_type: super::model::VarType) -> Option<&'static Variable> {
        (self.variables)()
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

/// One live instance; `fmi2Component` points at it.
pub struct Instance {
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
    /// Strings handed out by fmi2GetString, kept alive until the next call.
    pub string_buffer: Vec<CString>,
    /// Whether the model's initial outputs reflect every value set so far (Initialization
    /// Mode getters recompute them when not).
    pub initial_outputs_current: bool,
}

impl Instance {
    /// Calls the model's [`FmuModel::initial_outputs`] unless they already reflect every value
    /// set.
    pub fn refresh_initial_outputs(&mut self) -> Result<(), String> {
        if self.initial_outputs_current {
            return Ok(());
        }
        let mut log = Instance::model_log(&self.logger);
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
        self.logger.log(fmi2OK, "logEvents", message);
    }
    fn warning(&mut self, message: &str) {
        self.logger.log(fmi2Warning, "logStatusWarning", message);
    }
}

/// A saved FMU state: what fmi2SetFMUstate restores (not the logger, name or resources).
pub struct Snapshot {
    /// The GUID of the model it belongs to.
    pub guid: String,
    /// The call-sequence state.
    pub state: State,
    /// Start time.
    pub start_time: f64,
    /// Stop time.
    pub stop_time: Option<f64>,
    /// Communication point.
    pub time: f64,
    /// The model.
    pub model: Box<dyn DynModel>,
}

const MAGIC: &[u8; 8] = b"LARIOFMU";
const FORMAT_VERSION: u32 = 1;

impl Snapshot {
    /// Takes a snapshot of `instance`.
    pub fn of(instance: &Instance) -> Snapshot {
        Snapshot {
            guid: instance.entry.guid(),
            state: instance.state,
            start_time: instance.start_time,
            stop_time: instance.stop_time,
            time: instance.time,
            model: instance.model.clone_box(),
        }
    }

    /// Checks a state before it is restored or handed out from bytes: its times, and, for a
    /// state past initialization (whose parameters `fmi2ExitInitializationMode` checked when
    /// it was taken), the declared bounds of its parameters and the model's own checks. A
    /// state from before initialization is checked when it is initialized, like any other.
    pub fn validate(&self, entry: &ModelEntry) -> Result<(), String> {
        let invalid = |why: String| format!("the FMU state is invalid: {why}");
        super::bounds::check_snapshot_times(self.start_time, self.stop_time, self.time)
            .map_err(invalid)?;
        if matches!(
            self.state,
            State::Instantiated | State::InitializationMode | State::ConfigurationMode
        ) {
            return Ok(());
        }
        super::bounds::check_declared_bounds((entry.variables)(), self.model.as_ref())
            .map_err(invalid)?;
        self.model.check_restored().map_err(invalid)
    }

    /// Restores it into `instance`, which must be of the same model.
    pub fn restore(&self, instance: &mut Instance) -> Result<(), String> {
        if self.guid != instance.entry.guid() {
            return Err(format!(
                "the FMU state belongs to another model (GUID {}, this instance is {})",
                self.guid,
                instance.entry.guid()
            ));
        }
        self.validate(instance.entry)?;
        instance.state = self.state;
        instance.start_time = self.start_time;
        instance.stop_time = self.stop_time;
        instance.time = self.time;
        instance.model = self.model.clone_box();
        instance.initial_outputs_current = false;
        Ok(())
    }

    /// The byte layout: magic, format version, GUID, state, times, model bytes, and an FNV-1a
    /// checksum of all that precedes it, so a corrupt or foreign buffer is refused.
    pub fn to_bytes(&self) -> Result<Vec<u8>, String> {
        let model = self.model.to_bytes()?;
        let mut out = Vec::with_capacity(model.len() + 96);
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        out.extend_from_slice(&(self.guid.len() as u32).to_le_bytes());
        out.extend_from_slice(self.guid.as_bytes());
        out.push(self.state.code());
        out.extend_from_slice(&self.start_time.to_le_bytes());
        out.push(u8::from(self.stop_time.is_some()));
        out.extend_from_slice(&self.stop_time.unwrap_or(0.0).to_le_bytes());
        out.extend_from_slice(&self.time.to_le_bytes());
        out.extend_from_slice(&(model.len() as u64).to_le_bytes());
        out.extend_from_slice(&model);
        let checksum = fnv1a64(&out, 0xcbf2_9ce4_8422_2325);
        out.extend_from_slice(&checksum.to_le_bytes());
        Ok(out)
    }

    /// Reads [`Snapshot::to_bytes`] back for `entry`; any mismatch is an error, never a crash.
    pub fn from_bytes(bytes: &[u8], entry: &'static ModelEntry) -> Result<Snapshot, String> {
        let corrupt = |what: &str| format!("the serialized FMU state is invalid: {what}");
        if bytes.len() < MAGIC.len() + 8 || &bytes[..8] != MAGIC {
            return Err(corrupt("it does not start with lario's marker"));
        }
        let (body, checksum) = bytes.split_at(bytes.len() - 8);
        if fnv1a64(body, 0xcbf2_9ce4_8422_2325).to_le_bytes() != checksum {
            return Err(corrupt(
                "the checksum does not match (truncated or modified)",
            ));
        }
        let mut reader = ByteReader { bytes: &body[8..] };
        let version = u32::from_le_bytes(
            reader
                .take(4)
                .ok_or_else(|| corrupt("short"))?
                .try_into()
                .unwrap_or_default(),
        );
        if version != FORMAT_VERSION {
            return Err(corrupt(&format!(
                "format version {version}, this library reads {FORMAT_VERSION}"
            )));
        }
        let guid_len = reader.u32().ok_or_else(|| corrupt("short"))? as usize;
        let guid = String::from_utf8(
            reader
                .take(guid_len)
                .ok_or_else(|| corrupt("short"))?
                .to_vec(),
        )
        .map_err(|_| corrupt("the GUID is not UTF-8"))?;
        if guid != entry.guid() {
            return Err(format!(
                "the serialized FMU state belongs to another model (GUID {guid}, this instance is {})",
                entry.guid()
            ));
        }
        let state = reader
            .take(1)
            .and_then(|b| State::from_code(b[0]))
            .ok_or_else(|| corrupt("unknown state"))?;
        let start_time = reader.f64().ok_or_else(|| corrupt("short"))?;
        let has_stop = reader.take(1).ok_or_else(|| corrupt("short"))?[0] == 1;
        let stop = reader.f64().ok_or_else(|| corrupt("short"))?;
        let time = reader.f64().ok_or_else(|| corrupt("short"))?;
        let model_len = reader.u64().ok_or_else(|| corrupt("short"))? as usize;
        let model_bytes = reader
            .take(model_len)
            .ok_or_else(|| corrupt("the model part is truncated"))?;
        if !reader.bytes.is_empty() {
            return Err(corrupt("trailing bytes"));
        }
        let model = (entry.from_bytes)(model_bytes)?;
        let snapshot = Snapshot {
            guid,
            state,
            start_time,
            stop_time: has_stop.then_some(stop),
            time,
            model,
        };
        snapshot.validate(entry)?;
        Ok(snapshot)
    }
}

struct ByteReader<'a> {
    bytes: &'a [u8],
}

impl<'a> ByteReader<'a> {
    fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        if n > self.bytes.len() {
            return None;
        }
        let (head, tail) = self.bytes.split_at(n);
        self.bytes = tail;
        Some(head)
    }
    fn u32(&mut self) -> Option<u32> {
        self.take(4)
            .map(|b| u32::from_le_bytes(b.try_into().unwrap_or_default()))
    }
    fn u64(&mut self) -> Option<u64> {
        self.take(8)
            .map(|b| u64::from_le_bytes(b.try_into().unwrap_or_default()))
    }
    fn f64(&mut self) -> Option<f64> {
        self.take(8)
            .map(|b| f64::from_le_bytes(b.try_into().unwrap_or_default()))
    }
}
