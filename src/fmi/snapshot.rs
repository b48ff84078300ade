//! The FMU state: a snapshot of an instance that fmi2SetFMUstate and fmi3SetFMUState restore,
//! and its byte layout (fmi2SerializeFMUstate, fmi3SerializeFMUState), the same for both
//! standards.
//!
//! Compatibility: a serialized state is read back only by the same model table and crate
//! version. The GUID (a hash of the model's variable table, its dependencies and the crate
//! version) is checked before the model's bytes are decoded, and [`FORMAT_VERSION`] fixes the
//! layout around them. The model's bytes are postcard, which is not self-describing: every
//! field is read in order and `#[serde(default)]` could never supply a missing one, so the
//! structs of a model's state carry none for the sake of older states (the only ones left,
//! on the problem and plan types, serve `lario solve`'s PROBLEM.json and RESULT.json). A
//! state of another table or version is refused, never read in part.

use super::instance::{fnv1a64, DynModel, FmiVersion, Instance, ModelEntry, State};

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

/// The call-sequence states an FMU state can be taken in (the get function's allowed states
/// in either standard, without StepFailed, which lario never enters as it never returns
/// Discard). A state that claims another (Error, Fatal, Configuration Mode), even with a
/// correct checksum, is refused: restoring it would leave the instance unusable.
const TAKEN_IN: [State; 4] = [
    State::Instantiated,
    State::InitializationMode,
    State::StepComplete,
    State::Terminated,
];

/// The version of the byte layout of [`Snapshot::to_bytes`].
pub const FORMAT_VERSION: u32 = 1;

impl Snapshot {
    /// Takes a snapshot of `instance`.
    pub fn of(instance: &Instance) -> Snapshot {
        Snapshot {
            guid: instance.entry.guid(instance.version),
            state: instance.state,
            start_time: instance.start_time,
            stop_time: instance.stop_time,
            time: instance.time,
            model: instance.model.clone_box(),
        }
    }

    /// Checks a state before it is restored or handed out from bytes: its times, its
    /// call-sequence state (one a state can be taken in), and, for a state past initialization (whose parameters `fmi2ExitInitializationMode` checked when
    /// it was taken), the declared bounds of its parameters and the model's own checks. A
    /// state from before initialization is checked when it is initialized, like any other.
    pub fn validate(&self, entry: &'static ModelEntry, version: FmiVersion) -> Result<(), String> {
        let invalid = |why: String| format!("the FMU state is invalid: {why}");
        super::bounds::check_snapshot_times(self.start_time, self.stop_time, self.time)
            .map_err(invalid)?;
        if !TAKEN_IN.contains(&self.state) {
            return Err(invalid(format!(
                "it is in state {:?}, and a state is only taken in {}",
                self.state,
                TAKEN_IN
                    .iter()
                    .map(|s| format!("{s:?}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
        if matches!(self.state, State::Instantiated | State::InitializationMode) {
            return Ok(());
        }
        super::bounds::check_declared_bounds(entry.variables_for(version), self.model.as_ref())
            .map_err(invalid)?;
        self.model.check_restored().map_err(invalid)
    }

    /// Restores it into `instance`, which must be of the same model.
    pub fn restore(&self, instance: &mut Instance) -> Result<(), String> {
        let guid = instance.entry.guid(instance.version);
        if self.guid != guid {
            return Err(format!(
                "the FMU state belongs to another model (GUID {}, this instance is {guid})",
                self.guid
            ));
        }
        self.validate(instance.entry, instance.version)?;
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

    /// Reads [`Snapshot::to_bytes`] back for `entry` through `standard`'s interface; any
    /// mismatch is an error, never a crash.
    pub fn from_bytes(
        bytes: &[u8],
        entry: &'static ModelEntry,
        standard: FmiVersion,
    ) -> Result<Snapshot, String> {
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
        let expected = entry.guid(standard);
        if guid != expected {
            return Err(format!(
                "the serialized FMU state belongs to another model (GUID {guid}, this instance is {expected})"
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
        let model = entry.model_from_bytes(standard, model_bytes)?;
        let snapshot = Snapshot {
            guid,
            state,
            start_time,
            stop_time: has_stop.then_some(stop),
            time,
            model,
        };
        snapshot.validate(entry, standard)?;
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
