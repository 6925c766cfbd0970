//! Sweeps: envs × algorithms × seeds at one budget, as a TOML file whose runs are addressed by
//! index, so that a SLURM array task (`$SLURM_ARRAY_TASK_ID`) or a Kubernetes Indexed Job
//! (`$JOB_COMPLETION_INDEX`) runs exactly one, and a local pool runs them all.
//!
//! ```toml
//! name = "table1_gridworld"
//! steps = 2000000
//! seeds = [0, 1, 2]
//! envs = ["pass/CRB", "pass/PFS"]
//! out = "runs/table1"            # run directories: <out>/<task>/<preset>/<label>/seed<k>
//! configs = []                  # for every run, first
//! set = ["eval_interval=200000"]
//!
//! [task_configs]                 # then for the runs of one task (the env name before `/`)
//! pass = ["configs/ppo_gridworld.toml"]
//!
//! [[algos]]
//! algo = "eva-gen"
//! configs = ["configs/eva_gen.toml"]
//! set = []
//! ```
//!
//! Paths are relative to the working directory the sweep runs in (the repository root). Runs
//! are ordered env, then algorithm, then seed (index = (env·A + algo)·S + seed). A run whose
//! summary says completed is skipped, one with checkpoints is resumed, the others start.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::config::Config;
use crate::error::Error;
use crate::run::{self, Observer, RunOptions, RunOutcome};

/// One algorithm of a sweep with its own config files and overrides.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AlgoEntry {
    /// A recipe name (`evagen::RECIPES`).
    pub algo: String,
    /// Config files applied after the sweep's own.
    #[serde(default)]
    pub configs: Vec<PathBuf>,
    /// `key=value` overrides applied after the sweep's own.
    #[serde(default)]
    pub set: Vec<String>,
}

/// A sweep file (see the module docs).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sweep {
    /// What it reproduces (a table's name).
    pub name: String,
    /// Env steps of every run.
    pub steps: u64,
    /// Seeds of every (env, algorithm) cell.
    pub seeds: Vec<u64>,
    /// Environment registry names.
    pub envs: Vec<String>,
    /// Algorithms.
    pub algos: Vec<AlgoEntry>,
    /// Root of the run directories.
    #[serde(default = "default_out")]
    pub out: PathBuf,
    /// Config files applied to every run first.
    #[serde(default)]
    pub configs: Vec<PathBuf>,
    /// Config files of one task's runs (keyed by the env name's part before `/`, e.g. `pass`),
    /// applied after `configs` and before the algorithm's.
    #[serde(default)]
    pub task_configs: std::collections::BTreeMap<String, Vec<PathBuf>>,
    /// `key=value` overrides applied to every run after its config files.
    #[serde(default)]
    pub set: Vec<String>,
}

fn default_out() -> PathBuf {
    PathBuf::from("runs")
}

/// One run of a sweep.
#[derive(Debug, Clone)]
pub struct Planned {
    /// Its index in the sweep.
    pub index: usize,
    /// Its resolved config.
    pub config: Config,
    /// Its run directory.
    pub dir: PathBuf,
    /// The sweep's root of run directories.
    pub out: PathBuf,
}

/// Where a planned run stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Progress {
    /// Its summary says completed.
    Completed,
    /// It has checkpoints (it will be resumed).
    Started,
    /// Nothing on disk yet.
    New,
}

impl Progress {
    /// The word `sweep plan` prints.
    pub fn name(self) -> &'static str {
        match self {
            Progress::Completed => "completed",
            Progress::Started => "started",
            Progress::New => "new",
        }
    }
}

impl Sweep {
    /// Reads and checks a sweep file.
    pub fn read(path: &Path) -> Result<Sweep, Error> {
        let text = std::fs::read_to_string(path).map_err(Error::io("reading", path))?;
        let sweep: Sweep = toml::from_str(&text)
            .map_err(|e| Error::Parse { origin: path.display().to_string(), message: e.to_string() })?;
        let empty = [
            ("seeds", sweep.seeds.is_empty()),
            ("envs", sweep.envs.is_empty()),
            ("algos", sweep.algos.is_empty()),
        ];
        if let Some((key, _)) = empty.iter().find(|(_, e)| *e) {
            return Err(Error::InvalidValue {
                key: (*key).into(),
                value: "[]".into(),
                reason: format!("a sweep needs at least one ({})", path.display()),
            });
        }
        Ok(sweep)
    }

    /// How many runs it has.
    pub fn len(&self) -> usize {
        self.envs.len() * self.algos.len() * self.seeds.len()
    }

    /// Whether it has no runs (never, for a file [`Sweep::read`] accepted).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Run `index` with its resolved config (an error names a bad index or config).
    pub fn planned(&self, index: usize) -> Result<Planned, Error> {
        if index >= self.len() {
            return Err(Error::InvalidValue {
                key: "--index".into(),
                value: index.to_string(),
                reason: format!(
                    "sweep `{}` has {} runs, 0..={}",
                    self.name,
                    self.len(),
                    self.len().saturating_sub(1)
                ),
            });
        }
        let (per_env, seeds) = (self.algos.len() * self.seeds.len(), self.seeds.len());
        let env = &self.envs[index / per_env];
        let entry = &self.algos[index % per_env / seeds];
        let seed = self.seeds[index % seeds];
        let task = env.split('/').next().unwrap_or(env);
        let for_task = self.task_configs.get(task).into_iter().flatten();
        let files: Vec<PathBuf> =
            self.configs.iter().chain(for_task).chain(&entry.configs).cloned().collect();
        let sets: Vec<String> = self
            .set
            .iter()
            .chain(&entry.set)
            .cloned()
            .chain([
                format!("env=\"{env}\""),
                format!("algo=\"{}\"", entry.algo),
                format!("seed={seed}"),
                format!("steps={}", self.steps),
            ])
            .collect();
        let config = Config::resolve(&files, &sets)?;
        let dir = run::run_dir(&self.out, &config);
        Ok(Planned { index, config, dir, out: self.out.clone() })
    }

    /// Every run, in index order.
    pub fn plan(&self) -> Result<Vec<Planned>, Error> {
        (0..self.len()).map(|k| self.planned(k)).collect()
    }
}

impl Planned {
    /// Where it stands on disk.
    pub fn progress(&self) -> Progress {
        let summary = std::fs::read_to_string(self.dir.join("summary.json"))
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok());
        let done = summary.is_some_and(|s| {
            s["status"] == "completed" && s["env_steps"].as_u64().is_some_and(|n| n >= self.config.steps)
        });
        if done {
            Progress::Completed
        } else if run::latest_checkpoint(&self.dir).is_ok() {
            Progress::Started
        } else {
            Progress::New
        }
    }

    /// Runs it: nothing if completed, a resume if started, else a fresh run.
    pub fn execute(
        &self,
        opts: &RunOptions,
        observer: &mut dyn Observer,
    ) -> Result<Option<RunOutcome>, Error> {
        match self.progress() {
            Progress::Completed => Ok(None),
            Progress::Started => run::resume(&self.dir, Some(self.config.steps), opts, observer).map(Some),
            Progress::New => run::train(self.config.clone(), &self.out, opts, observer).map(Some),
        }
    }
}

/// A SLURM batch script running `sweep` (read from `file`) as an array of one task per run:
/// each task runs `evagen sweep run FILE --index $SLURM_ARRAY_TASK_ID` in `workdir`. Its task
/// logs go to `<out>/slurm-<job>_<task>.out`: that directory must exist when it is submitted.
pub fn slurm_script(sweep: &Sweep, file: &Path, workdir: &Path, exe: &Path, slurm: &SlurmOptions) -> String {
    let mut s = String::from("#!/bin/bash\n");
    s.push_str(&format!("#SBATCH --job-name={}\n", sweep.name));
    s.push_str(&format!("#SBATCH --array=0-{}\n", sweep.len().saturating_sub(1)));
    s.push_str(&format!("#SBATCH --cpus-per-task={}\n", slurm.cpus));
    s.push_str(&format!("#SBATCH --time={}\n", slurm.time));
    if let Some(p) = &slurm.partition {
        s.push_str(&format!("#SBATCH --partition={p}\n"));
    }
    s.push_str(&format!("#SBATCH --output={}/slurm-%A_%a.out\n", sweep.out.display()));
    s.push_str(&format!(
        "# {} runs of sweep `{}` ({} envs × {} algorithms × {} seeds, {} env steps each).\n",
        sweep.len(),
        sweep.name,
        sweep.envs.len(),
        sweep.algos.len(),
        sweep.seeds.len(),
        sweep.steps
    ));
    s.push_str("set -euo pipefail\n");
    s.push_str(&format!("cd {}\n", run::shell_quoted(&workdir.display().to_string())));
    s.push_str(&format!(
        "exec {} sweep run {} --index \"$SLURM_ARRAY_TASK_ID\" --quiet\n",
        run::shell_quoted(&exe.display().to_string()),
        run::shell_quoted(&file.display().to_string())
    ));
    s
}

/// What a SLURM array asks for per task.
#[derive(Debug, Clone)]
pub struct SlurmOptions {
    /// Partition (`--partition`), if any.
    pub partition: Option<String>,
    /// Wall-time limit per task (`--time`, e.g. `24:00:00`).
    pub time: String,
    /// CPUs per task (`--cpus-per-task`).
    pub cpus: usize,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A config file of one key, `ppo.epochs = 3`, for the combat runs.
    fn combat_file() -> PathBuf {
        let path = std::env::temp_dir().join(format!("evagen-sweep-{}-combat.toml", std::process::id()));
        std::fs::write(&path, "[ppo]\nepochs = 3\n").unwrap();
        path
    }

    fn sweep() -> Sweep {
        let text = r#"
            name = "tiny"
            steps = 1000
            seeds = [3, 4]
            envs = ["pass/CRB", "2m_vs_1z/CBC"]
            out = "/tmp/never-written"
            set = ["n_envs=2"]
            [task_configs]
            "2m_vs_1z" = ["COMBAT"]
            [[algos]]
            algo = "mappo"
            [[algos]]
            algo = "ippo"
            set = ["ppo.lr=1e-3"]
            [[algos]]
            algo = "eva-gen"
            "#;
        toml::from_str(&text.replace("COMBAT", &combat_file().display().to_string())).unwrap()
    }

    #[test]
    fn runs_are_ordered_env_then_algorithm_then_seed() {
        let s = sweep();
        assert_eq!(s.len(), 12);
        let plan = s.plan().unwrap();
        let keys: Vec<(String, String, u64)> =
            plan.iter().map(|p| (p.config.env.clone(), p.config.algo.clone(), p.config.seed)).collect();
        assert_eq!(keys[0], ("pass/CRB".into(), "mappo".into(), 3));
        assert_eq!(keys[1], ("pass/CRB".into(), "mappo".into(), 4));
        assert_eq!(keys[2], ("pass/CRB".into(), "ippo".into(), 3));
        assert_eq!(keys[7], ("2m_vs_1z/CBC".into(), "mappo".into(), 4));
        assert_eq!(keys[11], ("2m_vs_1z/CBC".into(), "eva-gen".into(), 4));
        assert!(plan.iter().all(|p| p.config.steps == 1000 && p.config.n_envs == 2));
        assert_eq!(plan[2].config.ppo.lr, 1e-3, "the algorithm's own overrides");
        assert_eq!(plan[0].config.ppo.lr, Config::default().ppo.lr);
        let epochs: Vec<usize> = plan.iter().map(|p| p.config.ppo.epochs).collect();
        assert_eq!(epochs, [vec![15; 6], vec![3; 6]].concat(), "the combat task's config file");
        assert!(plan[11].dir.ends_with("2m_vs_1z/CBC/eva-gen/seed4"), "{}", plan[11].dir.display());
        for (k, p) in plan.iter().enumerate() {
            assert_eq!(p.index, k);
            assert_eq!(p.progress(), Progress::New);
        }
    }

    #[test]
    fn a_bad_index_or_algorithm_is_named() {
        let s = sweep();
        let e = s.planned(12).unwrap_err().to_string();
        assert!(e.contains("--index") && e.contains("12 runs"), "{e}");
        let mut bad = sweep();
        bad.algos[1].algo = "mapo".into();
        let e = bad.planned(2).unwrap_err().to_string();
        assert!(e.contains("mapo"), "{e}");
    }

    #[test]
    fn the_slurm_script_is_an_array_over_every_index() {
        let s = sweep();
        let opts = SlurmOptions { partition: Some("cpu".into()), time: "02:00:00".into(), cpus: 2 };
        let script = slurm_script(
            &s,
            Path::new("configs/tables/x.toml"),
            Path::new("/work/my repo"),
            Path::new("/bin/evagen"),
            &opts,
        );
        for line in [
            "#SBATCH --array=0-11",
            "#SBATCH --partition=cpu",
            "#SBATCH --cpus-per-task=2",
            "#SBATCH --time=02:00:00",
            "cd '/work/my repo'",
            "exec /bin/evagen sweep run configs/tables/x.toml --index \"$SLURM_ARRAY_TASK_ID\" --quiet",
        ] {
            assert!(script.lines().any(|l| l == line), "missing {line:?} in\n{script}");
        }
    }
}
