//! Checkpoint files: a JSON header (config, counters, RNG and normaliser state), the model's
//! burnpack record, the optimizer's record, the extension's state (EVA-Gen's learner) and the
//! bonus's state (MACE's counts), with a checksum, written atomically.
//!
//! Layout: `EVGNCKPT` · u32 format · sections (header, model, optimizer, extension, bonus; an
//! empty section is an absent state) · u64 FNV-1a
//! checksum of everything before it, where sections = u32 count · (u64 length · bytes) × count.
//! All integers little-endian. [`pack`] / [`unpack`] also nest sections inside one part.

use std::io::Write;
use std::path::{Path, PathBuf};

use burn::module::Module;
use burn::optim::ModuleOptimizer;
use burn::store::ModuleRecord;
use burn::tensor::Bytes;

use crate::error::Error;

const MAGIC: &[u8; 8] = b"EVGNCKPT";
/// Version of the file layout; bump on any change.
pub const FORMAT: u32 = 3;

/// FNV-1a, 64 bit (Fowler, Noll, Vo).
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3))
}

/// The parts of a checkpoint.
#[derive(Debug)]
pub struct Parts {
    /// JSON header.
    pub header: Vec<u8>,
    /// Model record.
    pub model: Vec<u8>,
    /// Optimizer record.
    pub optimizer: Vec<u8>,
    /// The extension's state (EVA-Gen runs only).
    pub extension: Option<Vec<u8>>,
    /// The bonus's state (runs with a bonus only).
    pub bonus: Option<Vec<u8>>,
}

/// A module's parameters as bytes (a section of an extension's state).
pub fn module_bytes<M: Module>(module: &M) -> Result<Vec<u8>, String> {
    module.clone().into_record().into_bytes().map(|b| b.to_vec()).map_err(|e| e.to_string())
}

/// `module` with the parameters of [`module_bytes`]'s `bytes`; the error names `what`.
pub fn load_module<M: Module>(module: &M, bytes: &[u8], what: &str) -> Result<M, String> {
    let record = ModuleRecord::from_bytes(Bytes::from_bytes_vec(bytes.to_vec()))
        .map_err(|e| format!("{what}: {e}"))?;
    module.clone().try_load_record(record).map_err(|e| format!("{what} does not fit: {e}"))
}

/// An optimizer's state as bytes.
pub fn optimizer_bytes(optim: &ModuleOptimizer) -> Result<Vec<u8>, String> {
    optim.into_bytes().map(|b| b.to_vec()).map_err(|e| e.to_string())
}

/// `optim` with the state of [`optimizer_bytes`]'s `bytes`; the error names `what`.
pub fn load_optimizer(optim: &ModuleOptimizer, bytes: &[u8], what: &str) -> Result<ModuleOptimizer, String> {
    optim.clone().from_bytes(Bytes::from_bytes_vec(bytes.to_vec())).map_err(|e| format!("{what}: {e}"))
}

/// Length-prefixed sections: u32 count · (u64 length · bytes) × count.
pub fn pack(sections: &[&[u8]]) -> Vec<u8> {
    let mut buf = Vec::with_capacity(sections.iter().map(|s| s.len() + 8).sum::<usize>() + 4);
    buf.extend_from_slice(&(sections.len() as u32).to_le_bytes());
    for s in sections {
        buf.extend_from_slice(&(s.len() as u64).to_le_bytes());
        buf.extend_from_slice(s);
    }
    buf
}

/// The sections of a [`pack`]ed buffer, which must hold nothing else.
pub fn unpack(mut buf: &[u8]) -> Result<Vec<&[u8]>, String> {
    let mut take = |n: usize| -> Result<&[u8], String> {
        if buf.len() < n {
            return Err("truncated".into());
        }
        let (head, tail) = buf.split_at(n);
        buf = tail;
        Ok(head)
    };
    let count = u32::from_le_bytes(take(4)?.try_into().expect("4 bytes"));
    let mut sections = Vec::with_capacity(count.min(64) as usize);
    for _ in 0..count {
        let len = u64::from_le_bytes(take(8)?.try_into().expect("8 bytes"));
        sections.push(take(usize::try_from(len).map_err(|_| "section too long")?)?);
    }
    if !buf.is_empty() {
        return Err(format!("{} trailing bytes", buf.len()));
    }
    Ok(sections)
}

/// `f32` values as little-endian bytes.
pub fn f32_bytes(values: &[f32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// The `f32` values of [`f32_bytes`].
pub fn f32s(bytes: &[u8]) -> Result<Vec<f32>, String> {
    if !bytes.len().is_multiple_of(4) {
        return Err(format!("{} bytes is not a whole number of f32s", bytes.len()));
    }
    Ok(bytes.chunks_exact(4).map(|b| f32::from_le_bytes(b.try_into().expect("4 bytes"))).collect())
}

/// Writes `parts` to `path` through a temporary file and a rename, so a crash never leaves a
/// partial checkpoint under the final name.
pub fn write(path: &Path, parts: &Parts) -> Result<(), Error> {
    let (extension, bonus) = (parts.extension.as_deref(), parts.bonus.as_deref());
    let sections = [
        &parts.header[..],
        &parts.model,
        &parts.optimizer,
        extension.unwrap_or_default(),
        bonus.unwrap_or_default(),
    ];
    let mut buf = MAGIC.to_vec();
    buf.extend_from_slice(&FORMAT.to_le_bytes());
    buf.extend_from_slice(&pack(&sections));
    let sum = fnv1a(&buf);
    buf.extend_from_slice(&sum.to_le_bytes());
    let tmp = temp_path(path);
    let written = std::fs::File::create(&tmp).map_err(Error::io("creating", &tmp)).and_then(|mut f| {
        f.write_all(&buf).map_err(Error::io("writing", &tmp))?;
        f.sync_all().map_err(Error::io("syncing", &tmp))
    });
    // A failed write (a full disk) leaves no partial file behind.
    let result =
        written.and_then(|()| std::fs::rename(&tmp, path).map_err(Error::io("renaming into place", path)));
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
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
    let sections = unpack(&body[12..]).map_err(|e| bad(&e))?;
    let optional = |s: &[u8]| (!s.is_empty()).then(|| s.to_vec());
    match sections[..] {
        [header, model, optimizer, extension, bonus] => Ok(Parts {
            header: header.to_vec(),
            model: model.to_vec(),
            optimizer: optimizer.to_vec(),
            extension: optional(extension),
            bonus: optional(bonus),
        }),
        _ => Err(bad(&format!("{} sections, expected 5", sections.len()))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_corruption_is_detected() {
        let dir = std::env::temp_dir().join(format!("evagen-ckpt-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("a.ckpt");
        for (extension, bonus) in [(None, Some(vec![3])), (Some(vec![7; 9]), None)] {
            let parts = Parts {
                header: b"{}".to_vec(),
                model: vec![1, 2, 3],
                optimizer: vec![9; 100],
                extension: extension.clone(),
                bonus: bonus.clone(),
            };
            write(&path, &parts).unwrap();
            assert!(!temp_path(&path).exists());
            let back = read(&path).unwrap();
            assert_eq!(
                (back.header, back.model, back.optimizer),
                (parts.header, parts.model, parts.optimizer)
            );
            assert_eq!((back.extension, back.bonus), (extension, bonus));
        }
        let mut bytes = std::fs::read(&path).unwrap();
        bytes[20] ^= 1;
        std::fs::write(&path, &bytes).unwrap();
        assert!(read(&path).unwrap_err().to_string().contains("checksum"));
        std::fs::write(&path, b"hello").unwrap();
        assert!(read(&path).unwrap_err().to_string().contains("magic"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn sections_and_floats_round_trip_and_truncation_is_an_error() {
        let packed = pack(&[b"ab", b"", &f32_bytes(&[1.5, -2.0])]);
        let back = unpack(&packed).unwrap();
        assert_eq!((back[0], back[1]), (&b"ab"[..], &b""[..]));
        assert_eq!(f32s(back[2]).unwrap(), vec![1.5, -2.0]);
        assert!(unpack(&packed[..packed.len() - 1]).unwrap_err().contains("truncated"));
        assert!(unpack(&[packed.clone(), vec![0]].concat()).unwrap_err().contains("trailing"));
        assert!(f32s(&[0; 5]).is_err());
    }
}
