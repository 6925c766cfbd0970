//! `evagen envs`: the registry as a table or JSON.

use evagen_envs::registry;

/// Arguments of `evagen envs`.
#[derive(clap::Args)]
pub struct EnvsArgs {
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
}

/// Prints every registered environment.
pub fn run(args: &EnvsArgs) -> anyhow::Result<()> {
    let list = registry::list();
    if args.json {
        println!("{}", serde_json::to_string_pretty(&list)?);
        return Ok(());
    }
    println!(
        "{:<22} {:>6} {:>7} {:>9} {:>7} {:>6}  metrics",
        "name", "agents", "obs", "state", "actions", "limit"
    );
    for info in &list {
        let s = &info.spec;
        println!(
            "{:<22} {:>6} {:>7} {:>9} {:>7} {:>6}  {}",
            s.name,
            s.n_agents,
            s.obs_dim,
            s.state_dim,
            s.n_actions,
            s.episode_limit,
            info.metrics.join(",")
        );
    }
    Ok(())
}
