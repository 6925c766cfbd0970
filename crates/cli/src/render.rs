//! `evagen render`: one episode of an environment as an animated GIF.

use std::path::PathBuf;

use anyhow::Context;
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
    /// Registered environment name, e.g. `pass/TCB`.
    name: String,
    /// Policy that acts.
    #[arg(long, value_enum, default_value = "scripted")]
    policy: Policy,
    /// Episode seed.
    #[arg(long, default_value_t = 0)]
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
    let mut env = make_env(&args.name)?;
    let mut frames = Vec::new();
    let metrics = play_episode(env.as_mut(), args.seed, args.policy.into(), |env| frames.push(env.render()));
    if ext.as_deref() == Some("png") {
        frames[0].save(&args.out).with_context(|| format!("writing {}", args.out.display()))?;
    } else {
        write_gif(&args.out, &frames, args.delay_ms)
            .with_context(|| format!("writing {}", args.out.display()))?;
    }
    println!(
        "{}: {} frames, success {}, return {:.1}, length {} -> {}",
        args.name,
        frames.len(),
        metrics.success,
        metrics.episode_return,
        metrics.length,
        args.out.display()
    );
    Ok(())
}
