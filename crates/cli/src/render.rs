//! `evagen render`: one episode of an environment as an animated GIF, every frame under a
//! banner with the episode's name, a step counter and the env's colour legend.

use std::path::PathBuf;

use anyhow::Context;
use evagen::config::EvalPolicy;
use evagen::run::EvalOptions;
use evagen_envs::make_env_with;
use evagen_envs::render::write_gif;

use crate::envs::EnvOptionArgs;
use evagen_envs::rollout::{FixedPolicy, play_episode};
use image::RgbImage;
use plotters::prelude::*;

/// Height of the banner's title line and of each legend line.
const LINE: u32 = 17;

/// Where each legend entry goes: its (x, line), wrapped to frames `width` pixels wide (text
/// measured as the bitmap backend draws it).
fn legend_layout(
    legend: &[(&str, [u8; 3])],
    style: &TextStyle<'_>,
    width: u32,
) -> anyhow::Result<Vec<(i32, u32)>> {
    let mut probe = [0u8; 3];
    let area = BitMapBackend::with_buffer(&mut probe, (1, 1)).into_drawing_area();
    let (mut x, mut line, mut at) = (4i32, 0u32, Vec::new());
    for (name, _) in legend {
        let (tw, _) =
            area.estimate_text_size(name, style).map_err(|e| anyhow::anyhow!("measuring the legend: {e}"))?;
        let entry = 13 + tw as i32 + 10;
        if x > 4 && x + entry > width as i32 {
            (x, line) = (4, line + 1);
        }
        at.push((x, line));
        x += entry;
    }
    Ok(at)
}

/// `frames` under a banner: `title` with "step k / T", then the `legend`'s swatches on as many
/// lines as the frame's width needs.
fn captioned(frames: &[RgbImage], title: &str, legend: &[(&str, [u8; 3])]) -> anyhow::Result<Vec<RgbImage>> {
    crate::plot::register_font()?;
    let style = TextStyle::from(("sans-serif", 13).into_font()).color(&BLACK);
    let last = frames.len().saturating_sub(1);
    let width = frames.first().map_or(0, |f| f.width());
    let layout = legend_layout(legend, &style, width)?;
    let banner = LINE * (1 + layout.last().map_or(0, |(_, line)| line + 1)) + 4;
    frames
        .iter()
        .enumerate()
        .map(|(k, frame)| {
            let (w, h) = frame.dimensions();
            let mut pixels = vec![255u8; (w * (h + banner) * 3) as usize];
            {
                let root = BitMapBackend::with_buffer(&mut pixels, (w, h + banner)).into_drawing_area();
                let draw = |e: DrawingAreaErrorKind<_>| anyhow::anyhow!("drawing the banner: {e}");
                root.draw_text(&format!("{title} · step {k} / {last}"), &style, (4, 3)).map_err(draw)?;
                for ((name, [r, g, b]), (x, line)) in legend.iter().zip(&layout) {
                    let y = (LINE * (line + 1) + 3) as i32;
                    root.draw(&Rectangle::new(
                        [(*x, y + 2), (x + 10, y + 12)],
                        RGBColor(*r, *g, *b).filled(),
                    ))
                    .map_err(draw)?;
                    root.draw_text(name, &style, (x + 13, y)).map_err(draw)?;
                }
            }
            let mut image = RgbImage::from_raw(w, h + banner, pixels).expect("w × (h + banner) pixels");
            image::imageops::replace(&mut image, frame, 0, i64::from(banner));
            Ok(image)
        })
        .collect()
}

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
    /// Env options (without `--run`; a run renders with its own).
    #[command(flatten)]
    options: EnvOptionArgs,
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
    let mut legend: &[(&str, [u8; 3])] = &[];
    let title;
    let (label, metrics) = match &args.run {
        Some(dir) => {
            anyhow::ensure!(
                args.options.label().is_empty(),
                "--set: a run renders with its own env options (the [combat] table of its config.toml)"
            );
            let opts = EvalOptions {
                policy: args.sample.then_some(EvalPolicy::Sample),
                checkpoint: args.checkpoint,
                ..EvalOptions::default()
            };
            let mut trained_on = String::new();
            let (steps, policy, metrics) = evagen::run::watch(dir, &opts, |env| {
                trained_on.clone_from(&env.spec().name);
                legend = env.legend();
                frames.push(env.render());
            })
            .with_context(|| format!("rendering {}", dir.display()))?;
            if let Some(name) = args.name.as_ref().filter(|n| **n != trained_on) {
                anyhow::bail!(
                    "`{name}`: the run {} trained on `{trained_on}`; leave the name out",
                    dir.display()
                );
            }
            title = format!("{trained_on} at {steps} steps, {}", policy.name());
            (format!("{} ({trained_on}) at {steps} env steps, {}", dir.display(), policy.name()), metrics)
        }
        None => {
            let name = args.name.as_deref().expect("clap requires a name without --run");
            let mut env = make_env_with(name, &args.options.options(name)?)?;
            legend = env.legend();
            let metrics =
                play_episode(env.as_mut(), args.seed, args.policy.into(), |env| frames.push(env.render()));
            title = name.to_string();
            (name.to_string(), metrics)
        }
    };
    let frames = captioned(&frames, &title, legend)?;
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
