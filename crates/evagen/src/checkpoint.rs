//! Checkpoint files: a JSON header (config, counters, RNG and normaliser state), the model's
//! burnpack record and the optimizer's record, with a checksum, written atomically.
//!
//! Layout: `EVGNCKPT` · u32 format · (u64 length · bytes) × 3 (header, model, optimizer) ·
//! u64 FNV-1a checksum of everything before it. All integers little-endian.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::error::Error;

const MAGIC: &[u8; 8] = b"EVGNCKPT";
/// Version of the file layout; bump on any change.
pub const FORMAT: u32 = 1;

/// FNV-1a, 64 bit (Fowler, Noll, Vo).
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3))
}

/// The three parts of a checkpoint.
#[derive(Debug)]
pub struct Parts {
    /// JSON header.
    pub header: Vec<u8>,
    /// Model record.
    pub model: Vec<u8>,
    /// Optimizer record.
    pub optimizer: Vec<u8>,
}

/// Writes `parts` to `path` through a temporary file and a rename, so a crash never leaves a
/// partial checkpoint under the final name.
pub fn write(path: &Path, parts: &Parts) -> Result<(), Error> {
    let mut buf = Vec::with_capacity(parts.header.len() + parts.model.len() + parts.optimizer.len() + 48);
    buf.extend_from_slice(MAGIC);
    buf.extend_from_slice(&FORMAT.to_le_bytes());
    for part in [&parts.header, &parts.model, &parts.optimizer] {
        buf.extend_from_slice(&(part.len() as u64).to_le_bytes());
        buf.extend_from_slice(part);
    }
    let sum = fnv1a(&buf);
    buf.extend_from_slice(&sum.to_le_bytes());
    let tmp = temp_path(path);
    let mut f = std::fs::File::create(&tmp).map_err(Error::io("creating", &tmp))?;
    f.write_all(&buf).map_err(Error::io("writing", &tmp))?;
    f.sync_all().map_err(Error::io("syncing", &tmp))?;
    std::fs::rename(&tmp, path).map_err(Error::io("renaming into place", path))
}

/// The temporary name `path` is written under.
pub fn temp_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".tmp");
    path.with_file_name(name)
}

/// Reads and verifies a checkpoint file.
pub fn read(path: &Path) -> Result<Parts, Error> {
    let bad = |reason: &str| Error::Checkpoint { path: path.to_path_buf(), reason: reason.to_string() };
    let buf = std::fs::read(path).map_err(Error::io("reading", path))?;
    if buf.len() < MAGIC.len() + 4 + 8 || &buf[..8] != MAGIC {
        return Err(bad("not an evagen checkpoint (bad magic)"));
    }
    let (body, sum) = buf.split_at(buf.len() - 8);
    if fnv1a(body) != u64::from_le_bytes(sum.try_into().expect("8 bytes")) {
        return Err(bad("checksum mismatch: the file is corrupt or truncated"));
    }
    let format = u32::from_le_bytes(body[8..12].try_into().expect("4 bytes"));
    if format != FORMAT {
        return Err(bad(&format!("format {format}, this build reads format {FORMAT}")));
    }
    let mut rest = &body[12..];
    let mut take = || -> Result<Vec<u8>, Error> {
        if rest.len() < 8 {
            return Err(bad("truncated"));
        }
        let (len, tail) = rest.split_at(8);
        let len = u64::from_le_bytes(len.try_into().expect("8 bytes")) as usize;
        if tail.len() < len {
            return Err(bad("truncated"));
        }
        let (part, tail) = tail.split_at(len);
        rest = tail;
        Ok(part.to_vec())
    };
    Ok(Parts { header: take()?, model: take()?, optimizer: take()? })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_corruption_is_detected() {
        let dir = std::env::temp_dir().join(format!("evagen-ckpt-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("a.ckpt");
        let parts = Parts { header: b"{}".to_vec(), model: vec![1, 2, 3], optimizer: vec![9; 100] };
        write(&path, &parts).unwrap();
        assert!(!temp_path(&path).exists());
        let back = read(&path).unwrap();
        assert_eq!((back.header, back.model, back.optimizer), (parts.header, parts.model, parts.optimizer));
        let mut bytes = std::fs::read(&path).unwrap();
        bytes[20] ^= 1;
        std::fs::write(&path, &bytes).unwrap();
        assert!(read(&path).unwrap_err().to_string().contains("checksum"));
        std::fs::write(&path, b"hello").unwrap();
        assert!(read(&path).unwrap_err().to_string().contains("magic"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
