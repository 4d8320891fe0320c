//! The parameter database: holds the value of every parameter that was set, loads them
//! from a file at start-up and saves them by command. The file is postcard + CRC32; a
//! missing or corrupt file gives the defaults and a warning event, never a crash.

use crate::bus::ParamUpdate;
use crate::component::{CmdReply, CmdToken, Component, ComponentKind, Ctx};
use crate::defs::{CmdStatus, NoParams};
use crate::svc::ParamService;
use crate::value::Value;

/// The most parameters the database holds.
pub const CAPACITY: usize = 128;
/// The first bytes of a parameter file.
pub const MAGIC: [u8; 4] = *b"PRM1";

const CRC: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);

crate::commands! {
    /// Commands of the parameter database.
    pub enum ParamDbCmd {
        /// Writes every staged parameter to the file.
        SaveFile = 0x00 {},
    }
}

crate::events! {
    /// Events of the parameter database.
    pub enum ParamDbEvent {
        /// Parameters were loaded from the file.
        Loaded = 0x00 { count: u32 } ActivityHi "loaded {} parameters",
        /// There is no parameter file: defaults are used.
        FileMissing = 0x01 {} WarningLo "no parameter file: using defaults",
        /// The parameter file is corrupt: defaults are used.
        FileCorrupt = 0x02 { reason: u8 } WarningHi "parameter file corrupt (reason {}): using defaults",
        /// Parameters were saved.
        Saved = 0x03 { count: u32 } ActivityHi "saved {} parameters",
        /// Saving failed.
        SaveFailed = 0x04 {} WarningHi "could not write the parameter file",
        /// The database is full and a value was not staged.
        Full = 0x05 { id: u32 } WarningHi "parameter database full: {} not staged",
        /// A stored value was refused by its component at load: the default is used.
        Rejected = 0x06 { id: u32 } WarningLo "stored value of parameter {} refused at load: default used" throttle 20,
    }
}

crate::telemetry! {
    /// Channels of the parameter database.
    pub enum ParamDbTlm {
        /// Parameters held.
        Count = 0x00: u32 [on_change],
    }
}

/// Why a parameter file was refused (the `reason` of `FileCorrupt`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum FileError {
    /// Shorter than a header and a CRC.
    TooShort = 1,
    /// Not a parameter file.
    BadMagic = 2,
    /// The CRC does not match.
    BadCrc = 3,
    /// The entries do not decode.
    Format = 4,
}

/// The parameter database.
#[derive(Debug, Default)]
pub struct ParamDb {
    store: heapless::Vec<(u32, Value), CAPACITY>,
    #[cfg(feature = "std")]
    path: Option<std::path::PathBuf>,
}

impl ParamDb {
    /// A database without a file (values live only in memory).
    pub fn new() -> Self {
        Self::default()
    }

    /// A database backed by the file at `path`.
    #[cfg(feature = "std")]
    pub fn with_file(path: impl Into<std::path::PathBuf>) -> Self {
        Self {
            store: heapless::Vec::new(),
            path: Some(path.into()),
        }
    }

    /// The staged entries.
    pub fn entries(&self) -> &[(u32, Value)] {
        &self.store
    }

    /// Encodes entries as a parameter file: magic, postcard entries, CRC32 (little endian).
    #[cfg(feature = "std")]
    pub fn encode_file(entries: &[(u32, Value)]) -> Vec<u8> {
        let mut out = MAGIC.to_vec();
        let body = postcard::to_allocvec(entries).unwrap_or_default();
        out.extend_from_slice(&body);
        let crc = CRC.checksum(&out);
        out.extend_from_slice(&crc.to_le_bytes());
        out
    }

    /// Decodes a parameter file.
    pub fn decode_file(bytes: &[u8]) -> Result<heapless::Vec<(u32, Value), CAPACITY>, FileError> {
        if bytes.len() < MAGIC.len() + 4 {
            return Err(FileError::TooShort);
        }
        let (data, crc) = bytes.split_at(bytes.len() - 4);
        if data.get(..MAGIC.len()) != Some(&MAGIC[..]) {
            return Err(FileError::BadMagic);
        }
        if CRC.checksum(data).to_le_bytes()[..] != *crc {
            return Err(FileError::BadCrc);
        }
        let body = data.get(MAGIC.len()..).ok_or(FileError::TooShort)?;
        match postcard::take_from_bytes::<heapless::Vec<(u32, Value), CAPACITY>>(body) {
            Ok((v, [])) => Ok(v),
            _ => Err(FileError::Format),
        }
    }

    fn upsert(&mut self, id: u32, value: Value) -> bool {
        if let Some(e) = self.store.iter_mut().find(|e| e.0 == id) {
            e.1 = value;
            return true;
        }
        self.store.push((id, value)).is_ok()
    }
}

crate::ports! {
    impl ParamDb {
        sched [schedule],
        inputs {}
        /// Output ports of the parameter database (none).
        #[derive(Clone, Copy, Debug, PartialEq)]
        outputs ParamDbOut {}
    }
}

impl Component for ParamDb {
    const KIND: ComponentKind = ComponentKind::Passive;
    type Out = ParamDbOut;
    type Cmd = ParamDbCmd;
    type Event = ParamDbEvent;
    type Tlm = ParamDbTlm;
    type Param = NoParams;

    fn command(&mut self, ctx: &mut Ctx<'_, Self>, cmd: ParamDbCmd, _t: CmdToken) -> CmdReply {
        match cmd {
            ParamDbCmd::SaveFile {} => CmdReply::Done(self.save(ctx)),
        }
    }

    fn schedule(&mut self, ctx: &mut Ctx<'_, Self>) {
        ctx.tlm(ParamDbTlm::Count(crate::value::sat_u32(self.store.len())));
    }
}

impl ParamDb {
    #[cfg(feature = "std")]
    fn save(&mut self, ctx: &mut Ctx<'_, Self>) -> CmdStatus {
        let Some(path) = &self.path else {
            ctx.event(ParamDbEvent::SaveFailed {});
            return CmdStatus::ExecutionError;
        };
        let bytes = Self::encode_file(&self.store);
        // Write a temporary file and rename it, so a crash never leaves half a file.
        let tmp = path.with_extension("tmp");
        let ok = std::fs::write(&tmp, &bytes)
            .and_then(|()| std::fs::rename(&tmp, path))
            .is_ok();
        if ok {
            ctx.event(ParamDbEvent::Saved {
                count: crate::value::sat_u32(self.store.len()),
            });
            CmdStatus::Ok
        } else {
            ctx.event(ParamDbEvent::SaveFailed {});
            CmdStatus::ExecutionError
        }
    }

    #[cfg(not(feature = "std"))]
    fn save(&mut self, ctx: &mut Ctx<'_, Self>) -> CmdStatus {
        ctx.event(ParamDbEvent::SaveFailed {});
        CmdStatus::ExecutionError
    }
}

impl ParamService for ParamDb {
    fn load(&mut self, ctx: &mut Ctx<'_, Self>) {
        #[cfg(feature = "std")]
        {
            let Some(path) = &self.path else { return };
            match std::fs::read(path) {
                Err(_) => ctx.event(ParamDbEvent::FileMissing {}),
                Ok(bytes) => match Self::decode_file(&bytes) {
                    Ok(entries) => {
                        self.store = entries;
                        ctx.event(ParamDbEvent::Loaded {
                            count: crate::value::sat_u32(self.store.len()),
                        });
                    }
                    Err(e) => {
                        self.store.clear();
                        ctx.event(ParamDbEvent::FileCorrupt { reason: e as u8 });
                    }
                },
            }
        }
        #[cfg(not(feature = "std"))]
        let _ = ctx;
    }

    fn value(&self, id: u32) -> Option<Value> {
        self.store.iter().find(|e| e.0 == id).map(|e| e.1)
    }

    fn rejected(&mut self, ctx: &mut Ctx<'_, Self>, id: u32) {
        ctx.event(ParamDbEvent::Rejected { id });
    }

    fn stage(&mut self, ctx: &mut Ctx<'_, Self>, p: ParamUpdate) {
        if !self.upsert(p.id, p.value) {
            ctx.event(ParamDbEvent::Full { id: p.id });
        }
    }
}
