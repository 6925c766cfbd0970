//! TensorBoard event files beside the CSVs: `events.out.tfevents.<unix time>.evagen` in the
//! run directory (a new file per process; TensorBoard reads every file of a directory), one
//! scalar per log column. Written by hand (no well-kept Rust crate writes them without a
//! protobuf toolchain): TFRecord framing — u64 length, its masked CRC-32C, the bytes, their
//! masked CRC-32C (`tensorflow/core/lib/io/record_writer.cc`) — around `Event` protobufs
//! (`tensorflow/core/util/event.proto`: wall_time = 1 double, step = 2 int64, file_version = 3
//! string, summary = 5; `Summary.value` = 1, `Value.tag` = 1 string, `simple_value` = 2 float).

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use crate::error::Error;

/// CRC-32C (Castagnoli, reflected polynomial 0x82F63B78), bitwise.
pub fn crc32c(bytes: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &b in bytes {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 == 1 { (crc >> 1) ^ 0x82F6_3B78 } else { crc >> 1 };
        }
    }
    !crc
}

/// TFRecord's masked CRC: rotate right by 15 and add 0xa282ead8.
pub fn masked_crc(bytes: &[u8]) -> u32 {
    crc32c(bytes).rotate_right(15).wrapping_add(0xa282_ead8)
}

fn varint(mut v: u64, out: &mut Vec<u8>) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

/// A length-delimited protobuf field.
fn bytes_field(field: u32, bytes: &[u8], out: &mut Vec<u8>) {
    varint(u64::from(field << 3 | 2), out);
    varint(bytes.len() as u64, out);
    out.extend_from_slice(bytes);
}

/// An `Event` with `wall_time`, `step` and either a file version or scalar values.
fn event(wall_time: f64, step: u64, file_version: Option<&str>, scalars: &[(&str, f32)]) -> Vec<u8> {
    let mut e = vec![0x09];
    e.extend_from_slice(&wall_time.to_le_bytes());
    e.push(0x10);
    varint(step, &mut e);
    if let Some(v) = file_version {
        bytes_field(3, v.as_bytes(), &mut e);
    }
    if !scalars.is_empty() {
        let mut summary = Vec::new();
        for (tag, value) in scalars {
            let mut v = Vec::new();
            bytes_field(1, tag.as_bytes(), &mut v);
            v.push(0x15);
            v.extend_from_slice(&value.to_le_bytes());
            bytes_field(1, &v, &mut summary);
        }
        bytes_field(5, &summary, &mut e);
    }
    e
}

/// One run's event file.
pub struct EventWriter {
    file: BufWriter<File>,
    path: PathBuf,
}

fn now() -> f64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64())
}

impl EventWriter {
    /// A new event file in `dir`, starting with the file-version event.
    pub fn create(dir: &Path) -> Result<EventWriter, Error> {
        let wall = now();
        let mut path = dir.join(format!("events.out.tfevents.{}.evagen", wall as u64));
        let mut k = 1;
        while path.exists() {
            path = dir.join(format!("events.out.tfevents.{}.evagen.{k}", wall as u64));
            k += 1;
        }
        let file = File::create(&path).map_err(Error::io("creating", &path))?;
        let mut w = EventWriter { file: BufWriter::new(file), path };
        w.record(&event(wall, 0, Some("brain.Event:2"), &[]))?;
        Ok(w)
    }

    fn record(&mut self, data: &[u8]) -> Result<(), Error> {
        let len = (data.len() as u64).to_le_bytes();
        let mut rec = Vec::with_capacity(data.len() + 16);
        rec.extend_from_slice(&len);
        rec.extend_from_slice(&masked_crc(&len).to_le_bytes());
        rec.extend_from_slice(data);
        rec.extend_from_slice(&masked_crc(data).to_le_bytes());
        self.file.write_all(&rec).and_then(|()| self.file.flush()).map_err(Error::io("writing", &self.path))
    }

    /// One log row as scalars at its first cell's step: every other column whose cell is a
    /// number (empty cells skipped), tagged by its header.
    pub fn row(&mut self, header: &[String], row: &[String]) -> Result<(), Error> {
        let Some(step) = row.first().and_then(|s| s.parse::<u64>().ok()) else { return Ok(()) };
        let scalars: Vec<(&str, f32)> = header
            .iter()
            .zip(row)
            .skip(1)
            .filter_map(|(h, cell)| cell.parse::<f32>().ok().map(|v| (h.as_str(), v)))
            .collect();
        self.record(&event(now(), step, None, &scalars))
    }
}

/// The step of an `Event` (field 2), if its bytes hold one before anything this module does not
/// write.
fn event_step(mut data: &[u8]) -> Option<u64> {
    let varint = |data: &mut &[u8]| -> Option<u64> {
        let (mut v, mut shift) = (0u64, 0);
        loop {
            let (&byte, rest) = data.split_first()?;
            *data = rest;
            v |= u64::from(byte & 0x7f) << shift;
            if byte & 0x80 == 0 {
                return Some(v);
            }
            shift += 7;
        }
    };
    loop {
        match varint(&mut data)? {
            0x09 => data = data.get(8..)?, // wall_time, a double
            0x10 => return varint(&mut data),
            _ => return None,
        }
    }
}

/// The records of a TFRecord file that are whole (their CRCs check), as byte ranges with their
/// event's step; a record cut short by a kill, and all after it, are left out.
fn records(bytes: &[u8]) -> Vec<(std::ops::Range<usize>, Option<u64>)> {
    let (mut at, mut out) = (0, Vec::new());
    while let Some(header) = bytes.get(at..at + 12) {
        let (len_bytes, crc) = header.split_at(8);
        let len = u64::from_le_bytes(len_bytes.try_into().expect("8 bytes")) as usize;
        let whole = u32::from_le_bytes(crc.try_into().expect("4 bytes")) == masked_crc(len_bytes);
        let end = at + 16 + len;
        let Some(data) = bytes.get(at + 12..at + 12 + len).filter(|_| whole && end <= bytes.len()) else {
            break;
        };
        if u32::from_le_bytes(bytes[end - 4..end].try_into().expect("4 bytes")) != masked_crc(data) {
            break;
        }
        out.push((at..end, event_step(data)));
        at = end;
    }
    out
}

/// Drops from every event file in `dir` the events past `env_steps` and any record cut short,
/// as a resume from a checkpoint at `env_steps` does to the CSV logs (else TensorBoard shows
/// the steps that the killed process logged beyond it twice).
pub fn truncate_events(dir: &Path, env_steps: u64) -> Result<(), Error> {
    let entries = std::fs::read_dir(dir).map_err(Error::io("listing", dir))?;
    for entry in entries {
        let path = entry.map_err(Error::io("listing", dir))?.path();
        if !path.file_name().is_some_and(|n| n.to_string_lossy().starts_with("events.out.tfevents.")) {
            continue;
        }
        let bytes = std::fs::read(&path).map_err(Error::io("reading", &path))?;
        let kept: Vec<u8> = records(&bytes)
            .into_iter()
            .filter(|(_, step)| step.is_none_or(|s| s <= env_steps))
            .flat_map(|(range, _)| bytes[range].iter().copied())
            .collect();
        if kept != bytes {
            std::fs::write(&path, kept).map_err(Error::io("writing", &path))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One decoded scalar event: step and (tag, value) pairs.
    type Scalars = (u64, Vec<(String, f32)>);

    fn read_varint(b: &[u8], at: &mut usize) -> u64 {
        let (mut v, mut shift) = (0u64, 0);
        loop {
            let byte = b[*at];
            *at += 1;
            v |= u64::from(byte & 0x7f) << shift;
            if byte & 0x80 == 0 {
                return v;
            }
            shift += 7;
        }
    }

    /// The fields of a protobuf message: (field number, wire type, bytes of a length-delimited
    /// or fixed field, or the varint).
    fn fields(b: &[u8]) -> Vec<(u32, u8, Vec<u8>, u64)> {
        let mut at = 0;
        let mut out = Vec::new();
        while at < b.len() {
            let key = read_varint(b, &mut at);
            let (field, wire) = ((key >> 3) as u32, (key & 7) as u8);
            match wire {
                0 => out.push((field, wire, Vec::new(), read_varint(b, &mut at))),
                1 | 5 => {
                    let n = if wire == 1 { 8 } else { 4 };
                    out.push((field, wire, b[at..at + n].to_vec(), 0));
                    at += n;
                }
                2 => {
                    let n = read_varint(b, &mut at) as usize;
                    out.push((field, wire, b[at..at + n].to_vec(), 0));
                    at += n;
                }
                w => panic!("wire type {w}"),
            }
        }
        out
    }

    /// Reads an event file back, checking every CRC: the file version, then each scalar event.
    fn read_events(path: &Path) -> (String, Vec<Scalars>) {
        let b = std::fs::read(path).unwrap();
        let (mut at, mut version, mut events) = (0, String::new(), Vec::new());
        while at < b.len() {
            let len_bytes = &b[at..at + 8];
            let len = u64::from_le_bytes(len_bytes.try_into().unwrap()) as usize;
            assert_eq!(u32::from_le_bytes(b[at + 8..at + 12].try_into().unwrap()), masked_crc(len_bytes));
            let data = &b[at + 12..at + 12 + len];
            assert_eq!(
                u32::from_le_bytes(b[at + 12 + len..at + 16 + len].try_into().unwrap()),
                masked_crc(data)
            );
            at += 16 + len;
            let (mut step, mut scalars) = (0, Vec::new());
            for (field, _, bytes, v) in fields(data) {
                match field {
                    2 => step = v,
                    3 => version = String::from_utf8(bytes).unwrap(),
                    5 => {
                        for (_, _, value, _) in fields(&bytes) {
                            let f = fields(&value);
                            let tag = String::from_utf8(f[0].2.clone()).unwrap();
                            scalars.push((tag, f32::from_le_bytes(f[1].2[..4].try_into().unwrap())));
                        }
                    }
                    _ => {}
                }
            }
            if !scalars.is_empty() {
                events.push((step, scalars));
            }
        }
        (version, events)
    }

    #[test]
    fn crc32c_of_the_standard_check_string() {
        // The CRC-32C check value (RFC 3720, B.4).
        assert_eq!(crc32c(b"123456789"), 0xE306_9283);
        assert_eq!(crc32c(&[0u8; 32]), 0x8A91_36AA);
    }

    #[test]
    fn rows_read_back_with_their_steps_tags_and_values() {
        let dir = std::env::temp_dir().join(format!("evagen-tb-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut w = EventWriter::create(&dir).unwrap();
        let header: Vec<String> =
            ["env_steps", "eval/success_rate", "eval/return", "eva/g"].map(String::from).to_vec();
        w.row(&header, &["3200".into(), "0.5".into(), "-12.25".into(), String::new()]).unwrap();
        w.row(&header, &["6400".into(), "1".into(), "3e2".into(), "0.125".into()]).unwrap();
        let (version, events) = read_events(&w.path);
        assert_eq!(version, "brain.Event:2");
        let tags = |k: usize| events[k].1.clone();
        assert_eq!(events[0].0, 3200);
        assert_eq!(tags(0), vec![("eval/success_rate".into(), 0.5), ("eval/return".into(), -12.25)]);
        assert_eq!(events[1].0, 6400);
        assert_eq!(tags(1).last().unwrap(), &("eva/g".to_string(), 0.125));
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn truncation_drops_the_events_past_a_step_and_a_record_cut_short() {
        let dir = std::env::temp_dir().join(format!("evagen-tb-cut-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let header: Vec<String> = ["env_steps", "train/return"].map(String::from).to_vec();
        let mut w = EventWriter::create(&dir).unwrap();
        for step in [100u64, 200, 300, 400] {
            w.row(&header, &[step.to_string(), "1.5".into()]).unwrap();
        }
        let whole = std::fs::read(&w.path).unwrap();
        // A kill in the middle of a fifth record.
        let mut cut = whole.clone();
        cut.extend_from_slice(&whole[whole.len() - 30..whole.len() - 10]);
        std::fs::write(&w.path, &cut).unwrap();
        truncate_events(&dir, 200).unwrap();
        let (version, events) = read_events(&w.path);
        assert_eq!(version, "brain.Event:2", "the file-version event stays");
        assert_eq!(events.iter().map(|e| e.0).collect::<Vec<_>>(), vec![100, 200]);
        // Nothing past the step: the file is left as it is.
        let before = std::fs::read(&w.path).unwrap();
        truncate_events(&dir, 200).unwrap();
        assert_eq!(std::fs::read(&w.path).unwrap(), before);
        std::fs::remove_dir_all(dir).unwrap();
    }
}
