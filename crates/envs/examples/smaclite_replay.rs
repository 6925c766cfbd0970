//! Replays a file of SMAClite's recorded episodes (`smaclite-trajectories/1`, gzipped or not)
//! on evagen's combat simulator and prints the first difference (episode, step, tick, unit,
//! field, both values) or "all N ticks match".
//!
//! `cargo run --release -p evagen-envs --example smaclite_replay -- FILE [--each]`; with
//! `--each`, every episode is replayed and its first difference (or its tick count) printed.

use std::io::Read;
use std::process::ExitCode;

use evagen_envs::combat::replay;

fn main() -> ExitCode {
    let Some(path) = std::env::args().nth(1) else {
        eprintln!("usage: smaclite_replay FILE (a smaclite-trajectories/1 JSON file, optionally gzipped)");
        return ExitCode::from(2);
    };
    let text = match read(&path) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("{path}: {e}");
            return ExitCode::from(2);
        }
    };
    let fixture = match replay::parse(&text) {
        Ok(f) => f,
        Err(e) => {
            eprintln!("{path}: not a smaclite-trajectories/1 file: {e}");
            return ExitCode::from(2);
        }
    };
    if std::env::args().any(|a| a == "--each") {
        let mut failed = 0;
        for (k, e) in fixture.episodes.iter().enumerate() {
            match replay::replay(k, e) {
                Ok(ticks) => println!("episode {k} ({} {}): all {ticks} ticks match", e.map, e.policy),
                Err(m) => {
                    failed += 1;
                    println!("episode {k} ({} {}): {m}", e.map, e.policy);
                }
            }
        }
        println!("{} of {} episodes match", fixture.episodes.len() - failed, fixture.episodes.len());
        return if failed == 0 { ExitCode::SUCCESS } else { ExitCode::FAILURE };
    }
    match replay::replay_all(&fixture) {
        Ok(ticks) => {
            println!("all {ticks} ticks match ({} episodes)", fixture.episodes.len());
            ExitCode::SUCCESS
        }
        Err(m) => {
            println!("first mismatch: {m}");
            ExitCode::FAILURE
        }
    }
}

/// The file's text, gunzipped if it starts with gzip's magic bytes.
fn read(path: &str) -> std::io::Result<String> {
    let bytes = std::fs::read(path)?;
    let mut text = String::new();
    if bytes.starts_with(&[0x1f, 0x8b]) {
        flate2::read::GzDecoder::new(bytes.as_slice()).read_to_string(&mut text)?;
    } else {
        text =
            String::from_utf8(bytes).map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidData, e))?;
    }
    Ok(text)
}
