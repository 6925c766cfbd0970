//! The paper's own numbers for `evagen table --paper FILE`: a CSV with the header
//! `env,algo,primary,secondary`, one row per (env, method) the paper reports, values in the
//! table's units (GridWorld SR % and AUC %, combat WR % and ER, UAV-MEC SR % and VR_LS %), an
//! empty field where the paper gives none. The notes of this repository hold none of the paper's
//! numbers, so the file is the user's, with its source.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Context, Result, bail};

/// The paper's (primary, secondary) values per (env, method), and the file they came from.
pub(super) struct Paper {
    values: BTreeMap<(String, String), [Option<f64>; 2]>,
    /// The file read.
    pub source: std::path::PathBuf,
}

const HEADER: &str = "env,algo,primary,secondary";

impl Paper {
    /// Reads `path`; a malformed file is an error naming the line and the field.
    pub(super) fn read(path: &Path) -> Result<Paper> {
        let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
        match lines.next() {
            Some((_, h)) if h.trim() == HEADER => {}
            Some((_, other)) => bail!("{}: the first line must be `{HEADER}`, not `{other}`", path.display()),
            None => bail!("{}: empty; the first line must be `{HEADER}`", path.display()),
        }
        let mut values = BTreeMap::new();
        for (k, line) in lines {
            let at = || format!("{} line {}", path.display(), k + 1);
            let fields: Vec<&str> = line.split(',').map(str::trim).collect();
            let [env, algo, primary, secondary] = fields[..] else {
                bail!("{}: 4 fields (`{HEADER}`), not {}", at(), fields.len());
            };
            let number = |name: &str, f: &str| -> Result<Option<f64>> {
                (!f.is_empty())
                    .then(|| f.parse::<f64>())
                    .transpose()
                    .with_context(|| format!("{}: {name} `{f}` is not a number", at()))
            };
            let pair = [number("primary", primary)?, number("secondary", secondary)?];
            if values.insert((env.to_string(), algo.to_string()), pair).is_some() {
                bail!("{}: a second row for {env} / {algo}", at());
            }
        }
        Ok(Paper { values, source: path.to_path_buf() })
    }

    /// The paper's values for `env` and `algo` as a cell suffix (`paper 36.7 / –`), if it has a
    /// row for them.
    pub(super) fn text(&self, env: &str, algo: &str) -> Option<String> {
        let show = |v: Option<f64>| v.map_or("–".to_string(), |x| format!("{x:.1}"));
        let [p, s] = self.values.get(&(env.to_string(), algo.to_string()))?;
        Some(format!("paper {} / {}", show(*p), show(*s)))
    }
}
