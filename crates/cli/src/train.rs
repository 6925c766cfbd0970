//! `evagen train`, `evagen eval` and `evagen bench train`: thin fronts over `evagen::run`.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use evagen::run::{self, Observer, Progress, RunOptions, Status};
use evagen::{Config, EvalPolicy};
use indicatif::{ProgressBar, ProgressStyle};

use crate::signals::{self, Interrupt};

/// Options shared by `train` and `bench train` that resolve a config.
#[derive(Args)]
pub struct ConfigArgs {
    /// Environment, e.g. `pass/CRB` (see `evagen envs`).
    #[arg(long)]
    env: Option<String>,
    /// Algorithm: ippo | mappo | mace | cmimc | explaboff | eva-gen | eva-gen-wo-bf | eva-gen-wo-cib |
    /// eva-gen-wo-rsr.
    #[arg(long)]
    algo: Option<String>,
    /// Run seed.
    #[arg(long)]
    seed: Option<u64>,
    /// Total env steps.
    #[arg(long)]
    steps: Option<u64>,
    /// TOML configs over the defaults (configs/ppo.toml's values), applied in order: repeat it
    /// to compose, e.g. `--config configs/ppo_gridworld.toml --config configs/eva_gen.toml`.
    #[arg(long, value_name = "FILE")]
    config: Vec<PathBuf>,
    /// Override any config key, e.g. `--set ppo.lr=1e-3 --set network.gru=true`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
}

impl ConfigArgs {
    /// Whether any option that shapes the config was given.
    fn given(&self) -> bool {
        self.env.is_some() || self.algo.is_some() || !self.config.is_empty() || !self.set.is_empty()
    }

    /// Defaults ← `--config` ← `--set` ← the named flags; a key given both as a flag and as
    /// `--set` is refused (the flag would win without a word).
    fn resolve(&self) -> Result<Config> {
        for (flag, given) in [
            ("env", self.env.is_some()),
            ("algo", self.algo.is_some()),
            ("seed", self.seed.is_some()),
            ("steps", self.steps.is_some()),
        ] {
            if given && self.set.iter().any(|s| s.split('=').next().map(str::trim) == Some(flag)) {
                bail!("--{flag} and --set {flag}=… both given: give it once");
            }
        }
        let mut sets = self.set.clone();
        if let Some(env) = &self.env {
            sets.push(format!("env=\"{env}\""));
        }
        if let Some(algo) = &self.algo {
            sets.push(format!("algo=\"{algo}\""));
        }
        if let Some(seed) = self.seed {
            sets.push(format!("seed={seed}"));
        }
        if let Some(steps) = self.steps {
            sets.push(format!("steps={steps}"));
        }
        Ok(Config::resolve(&self.config, &sets)?)
    }
}

/// Arguments of `evagen train`.
#[derive(Args)]
pub struct TrainArgs {
    #[command(flatten)]
    config: ConfigArgs,
    /// Root of the run directories (`<out>/<task>/<preset>/<algo>/seed<k>/`).
    #[arg(long, default_value = "runs")]
    out: PathBuf,
    /// Continue the run in DIR from its newest checkpoint (`--steps` may extend its budget).
    #[arg(long, value_name = "DIR", conflicts_with_all = ["env", "algo", "seed", "config", "set"])]
    resume: Option<PathBuf>,
    /// With `--resume`: continue from the checkpoint at this env step instead of the newest
    /// (later checkpoints move to `checkpoints/superseded/`, the logs are cut back to it).
    #[arg(long, value_name = "STEP", requires = "resume")]
    checkpoint: Option<u64>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

/// Progress over env steps: an indicatif bar with an ETA on a terminal; when stderr is not one
/// (a cluster job's log), a plain line at most every [`LOG_EVERY`] instead.
pub(crate) struct Bar {
    bar: ProgressBar,
    /// When the last plain line was written (`None`: the bar is drawn, or `--quiet`).
    last_line: Option<std::time::Instant>,
}

/// Interval of the plain progress lines.
const LOG_EVERY: std::time::Duration = std::time::Duration::from_secs(60);

impl Bar {
    /// Removes the bar from the terminal.
    pub(crate) fn clear(&self) {
        self.bar.finish_and_clear();
    }

    fn new(quiet: bool) -> Bar {
        use std::io::IsTerminal;
        let terminal = std::io::stderr().is_terminal();
        let bar = if quiet || !terminal { ProgressBar::hidden() } else { ProgressBar::new(0) };
        bar.set_style(
            ProgressStyle::with_template(
                "{elapsed_precise} [{bar:30}] {human_pos}/{human_len} ETA {eta} {msg}",
            )
            .expect("valid template")
            .progress_chars("=> "),
        );
        let last_line = (!quiet && !terminal).then(std::time::Instant::now);
        Bar { bar, last_line }
    }
}

impl Observer for Bar {
    fn started(&mut self, dir: &Path, env_steps: u64, total: u64) {
        let line = format!("run directory: {}", dir.display());
        match self.last_line {
            Some(_) => eprintln!("{line}"),
            None => self.bar.println(line),
        }
        self.bar.set_length(total);
        self.bar.set_position(env_steps);
    }

    fn iteration(&mut self, p: &Progress<'_>) {
        let train = p.stats.train.as_ref().map_or(String::from("train -"), |t| {
            format!("train SR {:.2} R {:.1}", t.success_rate, t.mean_return)
        });
        let eval = p
            .last_eval
            .map_or(String::new(), |e| format!(" | eval SR {:.2} R {:.1}", e.success_rate, e.mean_return));
        self.bar.set_position(p.stats.env_steps);
        self.bar.set_message(format!("{:.0} steps/s | {train}{eval}", p.sps));
        if let Some(last) = &mut self.last_line {
            let done = p.stats.env_steps >= p.total_steps;
            if last.elapsed() >= LOG_EVERY || done {
                *last = std::time::Instant::now();
                let left = p.total_steps.saturating_sub(p.stats.env_steps) as f64 / p.sps.max(1e-9);
                eprintln!(
                    "{} / {} env steps ({:.1}%), ETA {:.0} min | {:.0} steps/s | {train}{eval}",
                    p.stats.env_steps,
                    p.total_steps,
                    100.0 * p.stats.env_steps as f64 / p.total_steps.max(1) as f64,
                    left / 60.0,
                    p.sps
                );
            }
        }
    }
}

/// Arguments of `evagen config`.
#[derive(Args)]
pub struct ConfigCmdArgs {
    #[command(flatten)]
    config: ConfigArgs,
    /// Print every key with its default and its comment (the shipped config files' documented
    /// tables: configs/ppo.toml, then the `[eva]`, `[mace]`, `[cmimc]` and `[explaboff]` tables).
    #[arg(long, conflicts_with_all = ["env", "algo", "seed", "steps", "config", "set"])]
    defaults: bool,
}

/// The shipped files whose tables document every key: (file, the table taken from it; `None`:
/// all of it).
const DOCUMENTED: [(&str, Option<&str>); 5] = [
    (include_str!("../../../configs/ppo.toml"), None),
    (include_str!("../../../configs/eva_gen.toml"), Some("[eva]")),
    (include_str!("../../../configs/mace.toml"), Some("[mace]")),
    (include_str!("../../../configs/cmimc.toml"), Some("[cmimc]")),
    (include_str!("../../../configs/explaboff.toml"), Some("[explaboff]")),
];

/// Every key with its default and comment, as TOML that resolves to the defaults.
pub fn documented_defaults() -> String {
    let mut out = String::new();
    for (text, table) in DOCUMENTED {
        let part = match table {
            None => text,
            Some(header) => {
                let start = text.find(&format!("\n{header}\n")).map_or(0, |k| k + 1);
                let rest = &text[start..];
                let end = rest[header.len()..].find("\n[").map_or(rest.len(), |k| k + header.len() + 1);
                &rest[..end]
            }
        };
        out.push_str(part.trim_end());
        out.push_str("\n\n");
    }
    out
}

/// Runs `evagen config`: prints the config these arguments resolve to, every key included, or
/// with `--defaults` every key's default with its comment.
pub fn run_config(args: &ConfigCmdArgs) -> Result<()> {
    if args.defaults {
        print!("{}", documented_defaults());
    } else {
        print!("{}", args.config.resolve()?.to_toml());
    }
    Ok(())
}

/// The options of a run started from the command line (SIGINT or SIGTERM asks for a checkpoint,
/// [`crate::signals`]), its progress display and the signal handle that gives its exit code.
pub(crate) fn interactive(quiet: bool) -> Result<(RunOptions, Bar, Interrupt)> {
    let interrupt = signals::for_a_run()?;
    let command = std::env::args().map(|a| run::shell_quoted(&a)).collect::<Vec<_>>().join(" ");
    Ok((RunOptions { command, stop: interrupt.stop.clone() }, Bar::new(quiet), interrupt))
}

/// Prints how a run ended and where it is.
pub(crate) fn print_outcome(outcome: &run::RunOutcome) {
    let s = &outcome.summary;
    let eval = s.final_eval.map_or(String::from("no evaluation"), |e| {
        format!("eval SR {:.3}, return {:.2}", e.success_rate, e.mean_return)
    });
    println!(
        "{:?}: {} {} seed {} — {} env steps in {:.1} s ({:.0} steps/s), {eval}",
        s.status, s.env, s.algo, s.seed, s.env_steps, s.wall_s, s.sps
    );
    println!("run directory: {}", outcome.dir.display());
}

/// Runs `evagen train`; returns its exit status: 0 completed, 128 + the signal that stopped it.
pub fn run_train(args: &TrainArgs) -> Result<std::process::ExitCode> {
    if args.checkpoint.is_some() && args.resume.is_none() {
        bail!("--checkpoint STEP picks the checkpoint a --resume continues from: give --resume DIR too");
    }
    if args.resume.is_none() && !args.config.given() {
        bail!(
            "nothing to train: give --env and --algo (or --config FILE), or --resume DIR \
             (`evagen train --help`; the README's first command is an example)"
        );
    }
    let (opts, mut bar, interrupt) = interactive(args.quiet)?;
    let outcome = match &args.resume {
        Some(dir) => match args.checkpoint {
            Some(step) => run::resume_from(dir, args.config.steps, step, &opts, &mut bar),
            None => run::resume(dir, args.config.steps, &opts, &mut bar),
        }
        .with_context(|| format!("resuming {}", dir.display()))?,
        None => run::train(args.config.resolve()?, &args.out, &opts, &mut bar)?,
    };
    bar.clear();
    print_outcome(&outcome);
    Ok(exit_code(outcome.summary.status, &interrupt))
}

/// The exit status of a run that ended with `status`: 0, or 128 + the signal that stopped it.
pub(crate) fn exit_code(status: Status, interrupt: &Interrupt) -> std::process::ExitCode {
    match status {
        Status::Completed => std::process::ExitCode::SUCCESS,
        Status::Interrupted => std::process::ExitCode::from(interrupt.exit_code()),
    }
}

/// Arguments of `evagen eval`.
#[derive(Args)]
pub struct EvalArgs {
    /// A run directory.
    #[arg(long, value_name = "DIR")]
    run: PathBuf,
    /// Episodes (default: the run's eval_episodes).
    #[arg(long)]
    episodes: Option<usize>,
    /// Sample actions from the policy instead of the run's `eval_policy` (greedy by default).
    #[arg(long)]
    sample: bool,
    /// Change how the trained run perceives, e.g. `--set eva.ddim_steps=1` (only keys that no
    /// trained network depends on: eva.ddim_steps, eva.belief, eva.drop_prob, eva.noise_std,
    /// eva.bandwidth_bits, eva.msg_bits).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// The checkpoint to evaluate, by its env steps (default: the newest).
    #[arg(long, value_name = "STEP")]
    checkpoint: Option<u64>,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// Runs `evagen eval`.
pub fn run_eval(args: &EvalArgs) -> Result<()> {
    let opts = run::EvalOptions {
        episodes: args.episodes,
        policy: args.sample.then_some(EvalPolicy::Sample),
        overrides: args.set.clone(),
        checkpoint: args.checkpoint,
    };
    let (env_steps, policy, e) =
        run::evaluate(&args.run, &opts).with_context(|| format!("evaluating {}", args.run.display()))?;
    if args.json {
        let value = serde_json::json!({
            "run": args.run, "env_steps": env_steps, "policy": policy.name(), "set": args.set, "eval": e
        });
        println!("{}", serde_json::to_string_pretty(&value)?);
    } else {
        println!(
            "{} at {env_steps} env steps, {} {} episode{}",
            args.run.display(),
            e.episodes,
            policy.name(),
            if e.episodes == 1 { "" } else { "s" }
        );
        if !args.set.is_empty() {
            println!("  with {}", args.set.join(" "));
        }
        println!("  eval/success_rate  {:.4}", e.success_rate);
        println!("  eval/return        {:.4}", e.mean_return);
        println!("  eval/length        {:.2}", e.mean_length);
        for (name, v) in &e.metrics {
            println!("  eval/{name:<13} {v:.4}");
        }
    }
    Ok(())
}

/// Arguments of `evagen bench train`.
#[derive(Args)]
pub struct BenchTrainArgs {
    #[command(flatten)]
    config: ConfigArgs,
    /// Timed iterations (after one warm-up).
    #[arg(long, default_value_t = 5)]
    iterations: usize,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// Runs `evagen bench train`.
pub fn run_bench_train(args: &BenchTrainArgs) -> Result<()> {
    if args.iterations == 0 {
        bail!("--iterations must be at least 1 (the timed iterations after one warm-up)");
    }
    let r = run::bench(args.config.resolve()?, args.iterations)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        println!(
            "{} {} E={} T={} hidden={} gru={} epochs={} threads={} fused={}: {:.0} env-steps/s, {:.0} agent-steps/s ({} env steps in {:.2} s)",
            r.env,
            r.algo,
            r.n_envs,
            r.rollout_len,
            r.hidden,
            r.gru,
            r.epochs,
            r.threads,
            r.fused,
            r.env_steps_per_s,
            r.agent_steps_per_s,
            r.env_steps,
            r.seconds,
        );
        println!(
            "compute: {:.2} MFLOP per env step (actor-critic matmuls), {:.1} GFLOP/s = {:.0}% of {} x {:.1} GFLOP/s (this machine's 256^3 matmul per thread)",
            r.flops_per_env_step as f64 / 1e6,
            r.gflops,
            100.0 * r.ceiling_fraction,
            r.threads,
            r.matmul_gflops_per_thread,
        );
        let t = &r.timing;
        let pct = |x: f64| 100.0 * x / r.seconds;
        println!(
            "time: env {:.0}%, acting {:.0}%, perceive hook (EVA-Gen beliefs) {:.0}%, advantages {:.0}%, after-advantages hook (EVA-Gen learner) {:.0}%, update {:.0}%",
            pct(t.env_s),
            pct(t.act_s),
            pct(t.belief_s),
            pct(t.advantage_s),
            pct(t.eva_learn_s),
            pct(t.update_s),
        );
        if let Some(flops) = r.belief_flops_per_decision {
            println!("belief sampler: {flops} matmul FLOPs per decision (one agent, one DDIM sample)");
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    /// `config --defaults` is valid TOML that resolves to the code's defaults, every section
    /// documented.
    #[test]
    fn documented_defaults_are_the_defaults() {
        let text = super::documented_defaults();
        let c = evagen::Config::from_toml(&text, "config --defaults").unwrap();
        assert_eq!(c, evagen::Config::default());
        for table in ["[ppo]", "[network]", "[eva]", "[mace]", "[cmimc]", "[explaboff]"] {
            assert_eq!(text.matches(&format!("\n{table}\n")).count(), 1, "{table} once");
        }
        assert!(text.contains("# d") && text.contains("`max_adv_c`"), "comments kept");
    }

    use super::*;

    /// Every path of this repository that `config --defaults` cites (a word starting with one
    /// of its top-level folders) exists.
    #[test]
    fn documented_defaults_cite_only_paths_that_exist() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let text = documented_defaults();
        let words = text.split(|c: char| c.is_whitespace() || "`(),;".contains(c));
        let cited: Vec<&str> = words
            .filter(|w| {
                ["configs/", "docs/", "results/", "scripts/", "crates/", "shared/"]
                    .iter()
                    .any(|d| w.starts_with(d))
            })
            .map(|w| w.trim_end_matches(['.', ':']))
            .collect();
        assert!(cited.len() >= 3, "{cited:?}");
        for path in cited {
            let path = path.split('§').next().unwrap_or(path).trim_end();
            assert!(
                root.join(path).exists(),
                "`config --defaults` cites {path}, which this repository lacks"
            );
        }
    }

    #[test]
    fn arguments_are_quoted_only_where_a_shell_needs_it() {
        assert_eq!(run::shell_quoted("--set"), "--set");
        assert_eq!(run::shell_quoted("ppo.lr=1e-3"), "ppo.lr=1e-3");
        assert_eq!(run::shell_quoted("algo=\"mappo\""), "'algo=\"mappo\"'");
        assert_eq!(run::shell_quoted("a b"), "'a b'");
        assert_eq!(run::shell_quoted("it's"), "'it'\\''s'");
        assert_eq!(run::shell_quoted(""), "''");
    }
}
