//! `evagen envs`: the registry as a table or JSON.

use evagen::config::Config;
use evagen_envs::{EnvOptions, registry};

/// `--set` for commands that build environments without a run: the env option keys of a run
/// config (`combat.collisions`, `combat.enemy_ai`, `combat.script`).
#[derive(clap::Args, Debug, Clone, Default)]
pub struct EnvOptionArgs {
    /// Set an env option, e.g. `--set combat.enemy_ai=attack_move` (repeatable; the `[combat]` keys
    /// of `evagen config --defaults`).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
}

impl EnvOptionArgs {
    /// The options these arguments give for env `name`, or an error naming a key that is not an
    /// env option or that `name` does not read.
    pub fn options(&self, name: &str) -> anyhow::Result<EnvOptions> {
        if let Some(bad) = self.set.iter().find(|s| !s.starts_with("combat.")) {
            anyhow::bail!("--set {bad}: only env options (combat.*) apply here");
        }
        let overrides: Vec<String> =
            std::iter::once(format!("env={name}")).chain(self.set.iter().cloned()).collect();
        Ok(Config::resolve(&[], &overrides)?.env_options())
    }

    /// The options as `--set` arguments that reproduce them ("" for none).
    pub fn label(&self) -> String {
        self.set.iter().map(|s| format!(" --set {s}")).collect()
    }
}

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
