//! `evagen render`: one episode of an environment as an animated GIF.

use std::path::PathBuf;

use anyhow::Context;
use evagen_envs::env::random_legal_actions;
use evagen_envs::render::write_gif;
use evagen_envs::{Views, env_rng, make_env};

/// Which policy acts in the rendered episode.
#[derive(Clone, Copy, clap::ValueEnum)]
enum Policy {
    /// Uniformly random legal actions.
    Random,
    /// The environment's privileged scripted policy.
    Scripted,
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
    let spec = env.spec().clone();
    let (mut obs, mut state, mut avail) = (
        vec![0.0; spec.n_agents * spec.obs_dim],
        vec![0.0; spec.state_dim],
        vec![false; spec.n_agents * spec.n_actions],
    );
    let mut rng = env_rng(args.seed, 1);
    let mut actions = vec![0; spec.n_agents];
    env.reset(args.seed, Views { obs: &mut obs, state: &mut state, avail: &mut avail });
    let mut frames = vec![env.render()];
    let metrics = loop {
        match args.policy {
            Policy::Random => random_legal_actions(&avail, spec.n_actions, &mut rng, &mut actions),
            Policy::Scripted => env.scripted_actions(&mut rng, &mut actions),
        }
        let out = env.step(&actions, Views { obs: &mut obs, state: &mut state, avail: &mut avail });
        frames.push(env.render());
        if let Some(m) = out.metrics {
            break m;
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
        spec.name,
        frames.len(),
        metrics.success,
        metrics.episode_return,
        metrics.length,
        args.out.display()
    );
    Ok(())
}
