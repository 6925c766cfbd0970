//! `evagen render`: one episode of an environment as an animated GIF.

use std::path::PathBuf;

use anyhow::Context;
use evagen::config::EvalPolicy;
use evagen::run::EvalOptions;
use evagen_envs::make_env;
use evagen_envs::render::write_gif;
use evagen_envs::rollout::{FixedPolicy, play_episode};

/// A policy that needs no training.
#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Policy {
    /// Uniformly random legal actions.
    Random,
    /// The environment's privileged scripted policy.
    Scripted,
}

impl From<Policy> for FixedPolicy {
    fn from(policy: Policy) -> Self {
        match policy {
            Policy::Random => FixedPolicy::Random,
            Policy::Scripted => FixedPolicy::Scripted,
        }
    }
}

/// Arguments of `evagen render`.
#[derive(clap::Args)]
pub struct RenderArgs {
    /// Registered environment name, e.g. `pass/TCB` (with `--run`: the run's own env).
    #[arg(required_unless_present = "run")]
    name: Option<String>,
    /// Policy that acts (without `--run`).
    #[arg(long, value_enum, default_value = "scripted", conflicts_with = "run")]
    policy: Policy,
    /// A trained run: draw its first evaluation episode, greedy unless `--sample`.
    #[arg(long, value_name = "DIR")]
    run: Option<PathBuf>,
    /// With `--run`: the checkpoint's env steps (default: the newest).
    #[arg(long, requires = "run")]
    checkpoint: Option<u64>,
    /// With `--run`: sample actions from the policy instead of taking the most likely.
    #[arg(long, requires = "run")]
    sample: bool,
    /// Episode seed (without `--run`; a run's episode is its first evaluation episode).
    #[arg(long, default_value_t = 0, conflicts_with = "run")]
    seed: u64,
    /// Output path: `.gif` for the episode, `.png` for its first frame.
    #[arg(long, default_value = "episode.gif")]
    out: PathBuf,
    /// Milliseconds per frame.
    #[arg(long, default_value_t = 80)]
    delay_ms: u32,
}

/// Runs `evagen render`.
pub fn run(args: &RenderArgs) -> anyhow::Result<()> {
    let ext = args.out.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    if !matches!(ext.as_deref(), Some("gif" | "png")) {
        anyhow::bail!(
            "--out {}: the file must end in .gif (the episode) or .png (its first frame)",
            args.out.display()
        );
    }
    let mut frames = Vec::new();
    let (label, metrics) = match &args.run {
        Some(dir) => {
            let opts = EvalOptions {
                policy: args.sample.then_some(EvalPolicy::Sample),
                checkpoint: args.checkpoint,
                ..EvalOptions::default()
            };
            let mut trained_on = String::new();
            let (steps, policy, metrics) = evagen::run::watch(dir, &opts, |env| {
                trained_on.clone_from(&env.spec().name);
                frames.push(env.render());
            })
            .with_context(|| format!("rendering {}", dir.display()))?;
            if let Some(name) = args.name.as_ref().filter(|n| **n != trained_on) {
                anyhow::bail!(
                    "`{name}`: the run {} trained on `{trained_on}`; leave the name out",
                    dir.display()
                );
            }
            (format!("{} ({trained_on}) at {steps} env steps, {}", dir.display(), policy.name()), metrics)
        }
        None => {
            let name = args.name.as_deref().expect("clap requires a name without --run");
            let mut env = make_env(name)?;
            let metrics =
                play_episode(env.as_mut(), args.seed, args.policy.into(), |env| frames.push(env.render()));
            (name.to_string(), metrics)
        }
    };
    if ext.as_deref() == Some("png") {
        frames[0].save(&args.out).with_context(|| format!("writing {}", args.out.display()))?;
    } else {
        write_gif(&args.out, &frames, args.delay_ms)
            .with_context(|| format!("writing {}", args.out.display()))?;
    }
    println!(
        "{}: {} frames, success {}, return {:.1}, length {} -> {}",
        label,
        frames.len(),
        metrics.success,
        metrics.episode_return,
        metrics.length,
        args.out.display()
    );
    Ok(())
}
