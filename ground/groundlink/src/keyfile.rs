//! Key files: 32 random bytes, mode 0600. A key file that others can read is refused
//! (both sides). Beside the key, small state files keep what must survive a process:
//! `KEY.ground-tx` (the ground's last uplink sequence number) and `KEY.flight-rx` (the
//! flight's highest accepted one).

use link::LinkKey;
use std::io::Write;
use std::os::unix::fs::{OpenOptionsExt, PermissionsExt};
use std::path::{Path, PathBuf};

/// Writes a new key (32 bytes from the OS's random source) to `path`, mode 0600; fails if
/// the file exists.
pub fn keygen(path: &Path) -> Result<LinkKey, String> {
    let mut b = [0u8; link::frame::KEY_LEN];
    getrandom::fill(&mut b).map_err(|e| format!("random source: {e}"))?;
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .open(path)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    f.write_all(&b)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    f.sync_all()
        .map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(LinkKey::new(b))
}

/// Reads a key file: refused unless it is exactly 32 bytes and neither group nor others
/// may read or write it.
pub fn load(path: &Path) -> Result<LinkKey, String> {
    let meta = std::fs::metadata(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mode = meta.permissions().mode();
    if mode & 0o077 != 0 {
        return Err(format!(
            "{}: key file is accessible to others (mode {:o}); chmod 600 it",
            path.display(),
            mode & 0o777
        ));
    }
    let b = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    LinkKey::from_slice(&b).ok_or_else(|| {
        format!(
            "{}: a key file holds exactly 32 bytes, not {}",
            path.display(),
            b.len()
        )
    })
}

/// The state file `suffix` beside a key file.
pub fn beside(key: &Path, suffix: &str) -> PathBuf {
    let mut s = key.as_os_str().to_owned();
    s.push(".");
    s.push(suffix);
    PathBuf::from(s)
}

/// Reads a counter from a state file (0 if there is none or it does not parse).
pub fn read_counter(path: &Path) -> u64 {
    std::fs::read_to_string(path)
        .ok()
        .and_then(|s| s.trim().parse().ok())
        .unwrap_or(0)
}

/// Writes a counter to a state file atomically (temporary file, sync, rename), mode 0600.
pub fn write_counter(path: &Path, n: u64) -> Result<(), String> {
    let tmp = beside(path, "tmp");
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .mode(0o600)
        .open(&tmp)
        .map_err(|e| format!("{}: {e}", tmp.display()))?;
    writeln!(f, "{n}").map_err(|e| format!("{}: {e}", tmp.display()))?;
    f.sync_all()
        .map_err(|e| format!("{}: {e}", tmp.display()))?;
    std::fs::rename(&tmp, path).map_err(|e| format!("{}: {e}", path.display()))
}

/// Microseconds since the Unix epoch, now.
pub fn unix_us() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as u64)
}

/// The ground's uplink sequence numbers, surviving the process: each is the later of the
/// Unix time in microseconds and one more than the last one used (kept in
/// `KEY.ground-tx`), so successive processes with the same key always go forward, and
/// several senders at once stay within the flight's anti-replay window.
#[derive(Debug)]
pub struct TxSeq {
    path: PathBuf,
    last: u64,
}

impl TxSeq {
    /// The sequence beside key file `key`.
    pub fn open(key: &Path) -> Self {
        let path = beside(key, "ground-tx");
        let last = read_counter(&path);
        Self { path, last }
    }

    /// The next number, persisted before it is returned.
    pub fn take(&mut self) -> Result<u64, String> {
        let n = unix_us().max(self.last.saturating_add(1));
        write_counter(&self.path, n)?;
        self.last = n;
        Ok(n)
    }
}
