//! `evagen baseline`: policies that need no training (random, the env's scripted heuristic)
//! over fixed-seed episodes, as a Markdown table of every episode metric (mean ± std).

use evagen_envs::make_env_with;
use evagen_envs::rollout::play_episode;
use rayon::prelude::*;

use crate::envs::EnvOptionArgs;
use crate::render::Policy;

/// Arguments of `evagen baseline`.
#[derive(clap::Args)]
pub struct BaselineArgs {
    /// Registered environment names, e.g. `urban/base dense/base`.
    #[arg(required = true)]
    names: Vec<String>,
    /// Policies to play (each gets its own rows).
    #[arg(long, value_enum, num_args = 1.., default_values = ["random", "scripted"])]
    policy: Vec<Policy>,
    /// Episodes per environment and policy; episode k uses seed `seed + k`.
    #[arg(long, default_value_t = 32)]
    episodes: u64,
    /// Seed of the first episode.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[command(flatten)]
    options: EnvOptionArgs,
}

fn mean_std(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    (mean, var.sqrt())
}

/// Runs `evagen baseline`.
pub fn run(args: &BaselineArgs) -> anyhow::Result<()> {
    anyhow::ensure!(args.episodes > 0, "--episodes must be at least 1");
    for name in &args.names {
        let options = args.options.options(name)?;
        let names = make_env_with(name, &options)?.metric_names();
        println!(
            "\n`{name}`{}, {} episodes (seeds {}–{}):\n",
            args.options.label(),
            args.episodes,
            args.seed,
            args.seed + args.episodes - 1
        );
        println!("| policy | success % | return | length | {} |", names.join(" | "));
        println!("|---|---|---|---|{}", "---|".repeat(names.len()));
        for &policy in &args.policy {
            let rows: Vec<Vec<f64>> = (0..args.episodes)
                .into_par_iter()
                .map(|k| {
                    let mut env = make_env_with(name, &options).expect("built above");
                    let m = play_episode(env.as_mut(), args.seed + k, policy.into(), |_| {});
                    let head = [
                        f64::from(u8::from(m.success)) * 100.0,
                        f64::from(m.episode_return),
                        f64::from(m.length),
                    ];
                    head.into_iter().chain(m.extra[..names.len()].iter().map(|&x| f64::from(x))).collect()
                })
                .collect();
            let cells: Vec<String> = (0..rows[0].len())
                .map(|c| {
                    let (mean, std) = mean_std(&rows.iter().map(|r| r[c]).collect::<Vec<_>>());
                    format!("{mean:.3} ± {std:.3}")
                })
                .collect();
            let label = if policy == Policy::Random { "random" } else { "scripted" };
            println!("| {label} | {} |", cells.join(" | "));
        }
    }
    Ok(())
}
