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
//! Config paths are relative to the sweep file's directory (`../ppo_gridworld.toml` from
//! `configs/tables/`); `out` is relative to the working directory. Runs are ordered env, then
//! algorithm, then seed (index = (env·A + algo)·S + seed). Seeds, envs and method labels are
//! each listed once: two entries of one algorithm need distinct `label`s, which name their run
//! directories.
//!
//! A run's identity is everything that defines it: env, method, seed and the whole resolved
//! config, as far as the run reads it ([`Config::canonical`]). The directory of a planned run is taken for it only if its `config.toml` resolves
//! to the same config (the budget `steps` and `keep_checkpoints` aside); otherwise the run
//! [`Progress::Differs`] and running it is an error that names the keys, unless forced. A run
//! that reached the sweep's budget is completed (a longer one counts for the sweep cut at its
//! budget), one with checkpoints short of it is resumed to it, the others start.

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
    /// The method's name in run directories and tables (the `label` key); default: the
    /// algorithm, with `+mace` where a bonus is added.
    #[serde(default)]
    pub label: Option<String>,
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
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Progress {
    /// It reached the sweep's budget.
    Completed,
    /// It has checkpoints short of the budget (it will be resumed).
    Started,
    /// Nothing on disk yet.
    New,
    /// Its directory holds a run of other settings: the differing keys, as `key: the run's
    /// value → the sweep's`.
    Differs(Vec<String>),
}

impl Progress {
    /// The word `sweep plan` prints.
    pub fn name(&self) -> &'static str {
        match self {
            Progress::Completed => "completed",
            Progress::Started => "started",
            Progress::New => "new",
            Progress::Differs(_) => "differs",
        }
    }
}

/// Keys a run directory may differ in from its planned config and still be that run: the
/// budget (a longer run counts cut at the sweep's budget, a shorter one is resumed to it) and
/// how many checkpoints it keeps.
pub const NOT_IDENTITY: [&str; 2] = ["steps", "keep_checkpoints"];

impl Sweep {
    /// Reads and checks a sweep file.
    pub fn read(path: &Path) -> Result<Sweep, Error> {
        let text = std::fs::read_to_string(path).map_err(Error::io("reading", path))?;
        let mut sweep: Sweep = toml::from_str(&text).map_err(|e| Error::Parse {
            origin: format!("sweep file {}", path.display()),
            message: e.to_string(),
        })?;
        let base = path.parent().unwrap_or(Path::new(""));
        let relative = |files: &mut Vec<PathBuf>| {
            for f in files.iter_mut().filter(|f| f.is_relative()) {
                *f = base.join(&*f);
            }
        };
        relative(&mut sweep.configs);
        sweep.task_configs.values_mut().for_each(relative);
        sweep.algos.iter_mut().for_each(|a| relative(&mut a.configs));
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
        let seeds: Vec<String> = sweep.seeds.iter().map(u64::to_string).collect();
        once("seeds", "seed", &seeds, path, "")?;
        once("envs", "env", &sweep.envs, path, "")?;
        let labels = (0..sweep.algos.len())
            .map(|a| Ok(sweep.planned(a * sweep.seeds.len())?.config.label()))
            .collect::<Result<Vec<_>, Error>>()?;
        let hint = "; two entries of one algorithm need distinct `label`s (e.g. label = \"mappo-lr1e-3\"), which name their run directories";
        once("algos", "method label", &labels, path, hint)?;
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
            .chain(entry.label.iter().map(|l| format!("label=\"{l}\"")))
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

/// Refuses a list of `what`s (the sweep key `key`) with a value twice, naming it.
fn once(key: &str, what: &str, values: &[String], path: &Path, hint: &str) -> Result<(), Error> {
    for (k, v) in values.iter().enumerate() {
        if values[..k].contains(v) {
            return Err(Error::InvalidValue {
                key: key.into(),
                value: v.clone(),
                reason: format!(
                    "the {what} `{v}` is listed twice in {}: every run of a sweep must be distinct{hint}",
                    path.display()
                ),
            });
        }
    }
    Ok(())
}

/// Where the run in `dir` stands against `config`, its planned config: whether its
/// `config.toml` is the same run ([`NOT_IDENTITY`] aside) and how far it got.
pub fn progress_of(dir: &Path, config: &Config) -> Result<Progress, Error> {
    let Some(found) = run::read_config(dir)? else {
        return Ok(Progress::New);
    };
    let differs = found.canonical().differences_except(&config.canonical(), &NOT_IDENTITY);
    if !differs.is_empty() {
        return Ok(Progress::Differs(differs));
    }
    if run::steps_done(dir)?.is_some_and(|n| n >= config.steps) {
        Ok(Progress::Completed)
    } else if run::latest_checkpoint(dir).is_ok() {
        Ok(Progress::Started)
    } else {
        Ok(Progress::New)
    }
}

impl Planned {
    /// Where it stands on disk (an unreadable `config.toml` is an error naming it).
    pub fn progress(&self) -> Result<Progress, Error> {
        progress_of(&self.dir, &self.config)
    }

    /// Runs it: nothing if completed, a resume to the sweep's budget if started, else a fresh
    /// run. A directory of other settings is an error naming the keys — unless `force`, which
    /// moves it aside to `<dir>.replaced<k>` (nothing is deleted) and starts afresh.
    pub fn execute(
        &self,
        opts: &RunOptions,
        observer: &mut dyn Observer,
        force: bool,
    ) -> Result<Option<RunOutcome>, Error> {
        match self.progress()? {
            Progress::Completed => Ok(None),
            Progress::Started => run::resume(&self.dir, Some(self.config.steps), opts, observer).map(Some),
            Progress::New => run::train(self.config.clone(), &self.out, opts, observer).map(Some),
            Progress::Differs(keys) if force => {
                let aside = run::move_aside(&self.dir)?;
                eprintln!(
                    "moved {} (other settings: {}) to {}",
                    self.dir.display(),
                    keys.join("; "),
                    aside.display()
                );
                run::train(self.config.clone(), &self.out, opts, observer).map(Some)
            }
            Progress::Differs(keys) => Err(self.differs_error(&keys)),
        }
    }

    /// The error of a run directory that holds other settings than this run's.
    pub fn differs_error(&self, keys: &[String]) -> Error {
        Error::RunDiffers { dir: self.dir.clone(), keys: keys.to_vec() }
    }
}

/// A SLURM batch script running `sweep` (read from `file`) as an array of one task per run:
/// each task runs `evagen sweep run FILE --index $SLURM_ARRAY_TASK_ID` in `workdir`. SLURM
/// sends the task SIGTERM `signal_before` seconds before its time limit (`--signal=B:TERM@…`);
/// the script passes it to the run, which writes a checkpoint and exits with 143, and the task
/// then requeues itself (`scontrol requeue`, `--requeue`) so that it resumes from that
/// checkpoint. Its task logs go to `<out>/slurm-<job>_<task>.out`: that directory must exist
/// when it is submitted.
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
    s.push_str(&format!("#SBATCH --signal=B:TERM@{}\n", slurm.signal_before));
    s.push_str("#SBATCH --requeue\n");
    s.push_str(&format!(
        "# {} runs of sweep `{}` ({} envs × {} algorithms × {} seeds, {} env steps each).\n",
        sweep.len(),
        sweep.name,
        sweep.envs.len(),
        sweep.algos.len(),
        sweep.seeds.len(),
        sweep.steps
    ));
    s.push_str(&format!(
        "# SIGTERM {} s before the time limit: the run checkpoints and exits 143, the task requeues\n\
         # itself and resumes. By hand: `sbatch` this script again, or\n\
         # `evagen sweep run FILE --index I` — completed runs are skipped, started ones resumed.\n",
        slurm.signal_before
    ));
    s.push_str("set -uo pipefail\n");
    s.push_str(&format!("cd {} || exit 1\n", run::shell_quoted(&workdir.display().to_string())));
    s.push_str(&format!(
        "{} sweep run {} --index \"$SLURM_ARRAY_TASK_ID\" --quiet &\n",
        run::shell_quoted(&exe.display().to_string()),
        run::shell_quoted(&file.display().to_string())
    ));
    s.push_str("pid=$!\n");
    s.push_str("trap 'kill -TERM \"$pid\"' TERM\n");
    s.push_str("wait \"$pid\"; status=$?\n");
    s.push_str("# The trap ends the first wait early; the second waits for the checkpoint.\n");
    s.push_str("if kill -0 \"$pid\" 2>/dev/null; then wait \"$pid\"; status=$?; fi\n");
    s.push_str("if [ \"$status\" -eq 143 ]; then\n");
    s.push_str("  scontrol requeue \"${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID}\"\n");
    s.push_str("fi\n");
    s.push_str("exit \"$status\"\n");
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
    /// Seconds before the time limit at which SLURM sends SIGTERM (`--signal=B:TERM@…`).
    pub signal_before: u32,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A config file of one key, `ppo.epochs = 3`, for the combat runs: a file of its own per
    /// call, since tests running in parallel would otherwise read one while another rewrites it.
    fn combat_file() -> PathBuf {
        static CALLS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
        let call = CALLS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let name = format!("evagen-sweep-{}-{call}-combat.toml", std::process::id());
        let path = std::env::temp_dir().join(name);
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
            assert_eq!(p.progress().unwrap(), Progress::New);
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
        let opts = SlurmOptions {
            partition: Some("cpu".into()),
            time: "02:00:00".into(),
            cpus: 2,
            signal_before: 120,
        };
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
            "#SBATCH --signal=B:TERM@120",
            "#SBATCH --requeue",
            "cd '/work/my repo' || exit 1",
            "/bin/evagen sweep run configs/tables/x.toml --index \"$SLURM_ARRAY_TASK_ID\" --quiet &",
            "trap 'kill -TERM \"$pid\"' TERM",
            "  scontrol requeue \"${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID}\"",
        ] {
            assert!(script.lines().any(|l| l == line), "missing {line:?} in\n{script}");
        }
    }
}
