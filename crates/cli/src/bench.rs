//! `evagen bench env`: throughput of vectorised environments under random legal actions, with
//! progress on stderr.

use std::time::Instant;

use evagen_envs::env::random_legal_actions;
use evagen_envs::{VecEnv, env_rng, make_env_with};

use crate::envs::EnvOptionArgs;

/// Arguments of `evagen bench env`.
#[derive(clap::Args)]
pub struct BenchEnvArgs {
    /// Registered environment names, e.g. `pass/TCB 8m/FULL`.
    #[arg(required = true)]
    names: Vec<String>,
    /// Number of parallel envs E.
    #[arg(long, default_value_t = 64)]
    envs: usize,
    /// Vectorised steps per timed repeat (after a warm-up of a tenth as many).
    #[arg(long, default_value_t = 20_000)]
    steps: usize,
    /// Timed repeats per env; the median is reported with the range.
    #[arg(long, default_value_t = 1)]
    repeat: usize,
    /// Stepping threads (1 = the calling thread only).
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// Seed of envs and actions.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Print one JSON object per env instead of text.
    #[arg(long, conflicts_with = "markdown")]
    json: bool,
    /// Print a Markdown table instead of text.
    #[arg(long)]
    markdown: bool,
    #[command(flatten)]
    options: EnvOptionArgs,
}

/// Result of benchmarking one environment.
#[derive(serde::Serialize)]
struct EnvBench {
    env: String,
    agents: usize,
    envs: usize,
    threads: usize,
    steps: usize,
    repeats: usize,
    /// Median over repeats.
    agent_steps_per_s: f64,
    /// Median over repeats.
    env_steps_per_s: f64,
    /// Slowest and fastest repeat, agent-steps/s.
    agent_steps_per_s_range: (f64, f64),
    /// Median agent-steps/s divided by the stepping threads.
    agent_steps_per_s_per_thread: f64,
}

/// Runs `evagen bench env`.
pub fn run_env(args: &BenchEnvArgs) -> anyhow::Result<()> {
    anyhow::ensure!(
        args.envs > 0 && args.steps > 0 && args.threads > 0 && args.repeat > 0,
        "--envs, --steps, --repeat and --threads must be positive"
    );
    anyhow::ensure!(
        args.threads <= evagen::config::MAX_THREADS,
        "--threads {}: at most {} (as a run's `threads`)",
        args.threads,
        evagen::config::MAX_THREADS
    );
    if args.markdown {
        println!(
            "| env | agents | envs | threads | agent-steps/s (median of {}) | range | env-steps/s |",
            args.repeat
        );
        println!("|---|---|---|---|---|---|---|");
    }
    let per_env = (args.steps / 10 + args.repeat * args.steps) as u64;
    let progress = Progress::new(args.names.len() as u64 * per_env);
    for (k, name) in args.names.iter().enumerate() {
        progress.start(name, k, args.names.len());
        let r = bench_one(name, args, &progress)?;
        if args.json {
            println!("{}", serde_json::to_string(&r)?);
        } else if args.markdown {
            let (lo, hi) = r.agent_steps_per_s_range;
            println!(
                "| {} | {} | {} | {} | {:.2} M | {:.2}–{:.2} M | {:.2} M |",
                r.env,
                r.agents,
                r.envs,
                r.threads,
                r.agent_steps_per_s / 1e6,
                lo / 1e6,
                hi / 1e6,
                r.env_steps_per_s / 1e6
            );
        } else {
            println!(
                "{}: {} envs x {} steps x {} repeat(s), {} thread(s): {:.2} M agent-steps/s ({:.2} M per thread), {:.2} M env-steps/s",
                r.env,
                r.envs,
                r.steps,
                r.repeats,
                r.threads,
                r.agent_steps_per_s / 1e6,
                r.agent_steps_per_s_per_thread / 1e6,
                r.env_steps_per_s / 1e6
            );
        }
    }
    progress.bar.finish_and_clear();
    Ok(())
}

/// Progress over the envs' warm-ups and timed repeats, counted in vectorised steps: a bar on a
/// terminal, else a line per env and, within an env, a line at most every [`LINE_EVERY`] on
/// stderr (stdout keeps only the results).
struct Progress {
    bar: indicatif::ProgressBar,
    terminal: bool,
    last_line: std::cell::Cell<Instant>,
}

/// Interval of the plain progress lines within one env.
const LINE_EVERY: std::time::Duration = std::time::Duration::from_secs(20);

/// How many times a warm-up or repeat reports its progress.
const TICKS: usize = 50;

impl Progress {
    fn new(steps: u64) -> Progress {
        use std::io::IsTerminal;
        let terminal = std::io::stderr().is_terminal();
        let bar =
            if terminal { indicatif::ProgressBar::new(steps) } else { indicatif::ProgressBar::hidden() };
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{elapsed_precise} [{bar:30}] {percent}% of the steps, ETA {eta} {msg}",
            )
            .expect("valid template")
            .progress_chars("=> "),
        );
        Progress { bar, terminal, last_line: std::cell::Cell::new(Instant::now()) }
    }

    fn start(&self, name: &str, k: usize, of: usize) {
        self.bar.set_message(name.to_string());
        if !self.terminal {
            eprintln!("bench env: {name} ({}/{of})", k + 1);
            self.last_line.set(Instant::now());
        }
    }

    /// `steps` more vectorised steps of `name` done, `done` of `total` in its current `phase`.
    fn advance(&self, steps: u64, name: &str, phase: &str, done: usize, total: usize) {
        self.bar.inc(steps);
        if !self.terminal && self.last_line.get().elapsed() >= LINE_EVERY {
            self.last_line.set(Instant::now());
            eprintln!("bench env: {name}: {phase}, {}% of its steps", 100 * done / total.max(1));
        }
    }
}

/// Times `args.repeat` runs of `args.steps` vectorised steps of `name`.
fn bench_one(name: &str, args: &BenchEnvArgs, progress: &Progress) -> anyhow::Result<EnvBench> {
    let options = args.options.options(name)?;
    let spec = make_env_with(name, &options)?.spec().clone();
    evagen::memory::check(
        || format!("--envs {} of {name}", args.envs),
        evagen::memory::env_bytes(&spec, args.envs),
    )?;
    let envs = (0..args.envs).map(|_| make_env_with(name, &options)).collect::<Result<Vec<_>, _>>()?;
    let mut venv = VecEnv::new(envs, args.seed, args.threads);
    let spec = venv.spec().clone();
    let mut rng = env_rng(args.seed, u64::MAX);
    let mut actions = vec![0; args.envs * spec.n_agents];
    let mut run = |venv: &mut VecEnv, steps: usize, phase: &str| {
        let tick = (steps / TICKS).max(1);
        let (start, mut reported) = (Instant::now(), 0);
        for t in 1..=steps {
            random_legal_actions(venv.avail(), spec.n_actions, &mut rng, &mut actions);
            venv.step(&actions);
            if t % tick == 0 || t == steps {
                progress.advance((t - reported) as u64, name, phase, t, steps);
                reported = t;
            }
        }
        start.elapsed().as_secs_f64()
    };
    run(&mut venv, args.steps / 10, "warm-up");
    let agent_steps = (args.steps * args.envs * spec.n_agents) as f64;
    let mut rates: Vec<f64> = (0..args.repeat)
        .map(|r| agent_steps / run(&mut venv, args.steps, &format!("repeat {} of {}", r + 1, args.repeat)))
        .collect();
    rates.sort_by(f64::total_cmp);
    let median = rates[rates.len() / 2];
    Ok(EnvBench {
        env: name.to_string(),
        agents: spec.n_agents,
        envs: args.envs,
        threads: args.threads,
        steps: args.steps,
        repeats: args.repeat,
        agent_steps_per_s: median,
        env_steps_per_s: median / spec.n_agents as f64,
        agent_steps_per_s_range: (rates[0], rates[rates.len() - 1]),
        agent_steps_per_s_per_thread: median / args.threads as f64,
    })
}
