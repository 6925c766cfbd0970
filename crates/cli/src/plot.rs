//! `evagen plot`: the evaluation curves of runs against env steps — per (env, algorithm) group
//! the mean over seeds and a 95% confidence band (Student's t over the seeds) — to a PNG or SVG.

use std::path::PathBuf;

use anyhow::{Context, bail};
use evagen::run::{read_eval_columns, read_train_columns};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontStyle;

use crate::runs;

/// DejaVu Sans (Bitstream Vera licence, `assets/DejaVuSans.LICENSE`): the bitmap backend draws
/// text with a font it is given, and a machine may have none installed.
const FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// Makes the bundled font plotters' `sans-serif` (the bitmap backend has no other).
pub(crate) fn register_font() -> anyhow::Result<()> {
    plotters::style::register_font("sans-serif", FontStyle::Normal, FONT)
        .map_err(|_| anyhow::anyhow!("the bundled font is unreadable"))
}

/// Two-sided 95% quantiles of Student's t for 1..=30 degrees of freedom (beyond: 1.96).
const T_975: [f64; 30] = [
    12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145, 2.131,
    2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042,
];

/// The largest side of a plot, in pixels (a 8192² RGB image is 192 MiB).
const MAX_SIDE: u32 = 8192;

/// What a plot draws.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Metric {
    /// Evaluation success rate, %.
    Success,
    /// Evaluation mean team return.
    Return,
}

/// Arguments of `evagen plot`.
#[derive(clap::Args)]
pub struct PlotArgs {
    /// Directories searched (recursively) for run directories (those holding `config.toml`).
    #[arg(required = true)]
    dirs: Vec<PathBuf>,
    /// The image to write: `.png` or `.svg`.
    #[arg(long, value_name = "FILE")]
    out: PathBuf,
    /// The evaluation curve to draw.
    #[arg(long, value_enum, default_value = "success")]
    metric: Metric,
    /// Draw this column instead of `--metric`, on its own scale: an `eval.csv` metric, e.g.
    /// `vr_ls` (UAV-MEC) or `enemies_killed` (combat), or a `train.csv` column (one point per
    /// iteration), e.g. `loss/entropy`, `train/success_rate`, `reward/novelty`.
    #[arg(long, value_name = "NAME")]
    column: Option<String>,
    /// Image width in pixels.
    #[arg(long, default_value_t = 960)]
    width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 600)]
    height: u32,
    /// Caption (default: the environments plotted).
    #[arg(long)]
    title: Option<String>,
}

/// One run's evaluation curve: (env steps, value) per evaluation.
type Curve = Vec<(f64, f64)>;

/// One group's curve: at each evaluation, (env steps, mean, band low, band high).
#[derive(Debug, Clone, PartialEq)]
pub struct Band {
    /// Legend text: env, algorithm and seed count.
    pub label: String,
    /// The points, in env-step order.
    pub points: Vec<(f64, f64, f64, f64)>,
}

/// The mean over `curves` (one per seed, each `(env steps, value)` at the same evaluations) and
/// its 95% t-interval at each evaluation the curves share, clamped to `range`; one curve gives
/// no band (low = high = the value).
pub fn band(label: String, curves: &[Curve], range: (f64, f64)) -> Band {
    let len = curves.iter().map(Vec::len).min().unwrap_or(0);
    let n = curves.len() as f64;
    let points = (0..len)
        .map(|k| {
            let x = curves.iter().map(|c| c[k].0).sum::<f64>() / n;
            let mean = curves.iter().map(|c| c[k].1).sum::<f64>() / n;
            let half = if curves.len() > 1 {
                let var = curves.iter().map(|c| (c[k].1 - mean).powi(2)).sum::<f64>() / (n - 1.0);
                T_975.get(curves.len() - 2).copied().unwrap_or(1.96) * (var / n).sqrt()
            } else {
                0.0
            };
            let clamp = |v: f64| v.clamp(range.0, range.1);
            (x, mean, clamp(mean - half), clamp(mean + half))
        })
        .collect();
    Band { label, points }
}

/// Runs `evagen plot`.
pub fn run(args: &PlotArgs) -> anyhow::Result<()> {
    let ext = args.out.extension().and_then(|e| e.to_str()).unwrap_or_default().to_ascii_lowercase();
    if ext != "png" && ext != "svg" {
        bail!("--out {}: the image must be a .png or an .svg", args.out.display());
    }
    if args.width < 200 || args.height < 150 || args.width > MAX_SIDE || args.height > MAX_SIDE {
        bail!(
            "--width {} --height {}: an image between 200 × 150 and {MAX_SIDE} × {MAX_SIDE} pixels",
            args.width,
            args.height
        );
    }
    let groups = runs::group(runs::find(&args.dirs)?);
    let mut curves: Vec<(String, Vec<Curve>)> = Vec::new();
    for group in &groups {
        let mut of_group = Vec::new();
        for run in &group.runs {
            let curve: Curve = match args.column.as_deref().map(Column::of) {
                Some(column) => {
                    let rows = match &column {
                        Column::Eval(name) => read_eval_columns(&run.dir, &[&format!("eval/{name}")])?,
                        Column::Train(name) => read_train_columns(&run.dir, &[name])?,
                    };
                    rows.into_iter().map(|(steps, v)| (steps as f64, f64::from(v[0]))).collect()
                }
                None => run
                    .curve
                    .iter()
                    .map(|p| {
                        let value = match args.metric {
                            Metric::Success => 100.0 * f64::from(p.success_rate),
                            Metric::Return => f64::from(p.mean_return),
                        };
                        (p.env_steps as f64, value)
                    })
                    .collect(),
            };
            of_group.push(curve);
        }
        if of_group.iter().all(|c| c.is_empty()) {
            let what = args.column.as_deref().unwrap_or("evaluation");
            eprintln!("{} {}: its runs have no `{what}` values; not drawn", group.env, group.label);
            continue;
        }
        let seeds = group.runs.len();
        let mut label =
            format!("{} {} ({seeds} seed{})", group.env, group.label, if seeds == 1 { "" } else { "s" });
        if let Some(note) = group.length_note() {
            eprintln!("{} {}: {note}; the curve stops where the shortest does", group.env, group.label);
            label.push_str(", cut at the shortest");
        }
        curves.push((label, of_group));
    }
    let axis = match args.column.as_deref().map(Column::of) {
        Some(Column::Eval(name)) => Axis::Free(format!("evaluation {name}")),
        Some(Column::Train(name)) => Axis::Free(format!("training {name} (per iteration)")),
        None if args.metric == Metric::Success => Axis::Percent,
        None => Axis::Free("evaluation return".to_string()),
    };
    let range = match axis {
        Axis::Percent => (0.0, 100.0),
        Axis::Free(_) => (f64::NEG_INFINITY, f64::INFINITY),
    };
    if curves.is_empty() {
        bail!("no run under the given directories has values to draw");
    }
    let bands: Vec<Band> = curves.into_iter().map(|(label, c)| band(label, &c, range)).collect();
    let envs: Vec<&str> = {
        let mut e: Vec<&str> = groups.iter().map(|g| g.env.as_str()).collect();
        e.dedup();
        e
    };
    let title = args.title.clone().unwrap_or_else(|| envs.join(", "));
    let (w, h) = (args.width, args.height);
    register_font()?;
    if ext == "svg" {
        draw(SVGBackend::new(&args.out, (w, h)).into_drawing_area(), &bands, &title, &axis)?;
    } else {
        let mut pixels = vec![0u8; (w * h * 3) as usize];
        draw(BitMapBackend::with_buffer(&mut pixels, (w, h)).into_drawing_area(), &bands, &title, &axis)?;
        let image = image::RgbImage::from_raw(w, h, pixels).expect("the buffer has w × h pixels");
        image.save(&args.out).with_context(|| format!("writing {}", args.out.display()))?;
    }
    println!(
        "{}: {} curve{} from {} runs",
        args.out.display(),
        bands.len(),
        if bands.len() == 1 { "" } else { "s" },
        groups.iter().map(|g| g.runs.len()).sum::<usize>()
    );
    Ok(())
}

/// A `--column`: an evaluation metric (`eval.csv`'s `eval/<name>`) or a `train.csv` column.
enum Column<'a> {
    /// An `eval.csv` metric, without its `eval/` prefix.
    Eval(&'a str),
    /// A `train.csv` column by its full name (`loss/entropy`).
    Train(&'a str),
}

impl<'a> Column<'a> {
    /// `eval/<name>` and a bare name are evaluation metrics; any other `<table>/<name>` is a
    /// `train.csv` column.
    fn of(name: &'a str) -> Column<'a> {
        match name.strip_prefix("eval/") {
            Some(metric) => Column::Eval(metric),
            None if name.contains('/') => Column::Train(name),
            None => Column::Eval(name),
        }
    }
}

/// The y axis of a plot.
enum Axis {
    /// A success rate, 0–100 %.
    Percent,
    /// Any other value, on the data's range, with this label.
    Free(String),
}

/// Draws `bands` on `root`: axes, each band filled translucent, each mean as a line, a legend.
fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    bands: &[Band],
    title: &str,
    axis: &Axis,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let fail = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow::anyhow!("drawing the plot: {e}");
    root.fill(&WHITE).map_err(fail)?;
    let all = bands.iter().flat_map(|b| &b.points);
    let x_max = all.clone().map(|p| p.0).fold(1.0, f64::max);
    let (y_min, y_max) = match axis {
        Axis::Percent => (0.0, 100.0),
        Axis::Free(_) => {
            let lo = all.clone().map(|p| p.2).fold(f64::INFINITY, f64::min);
            let hi = all.clone().map(|p| p.3).fold(f64::NEG_INFINITY, f64::max);
            if lo.is_finite() && hi > lo { (lo, hi) } else { (lo.min(0.0), lo.max(0.0) + 1.0) }
        }
    };
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..x_max, y_min..y_max)
        .map_err(fail)?;
    chart
        .configure_mesh()
        .x_desc("env steps")
        .y_desc(match axis {
            Axis::Percent => "evaluation success rate, %",
            Axis::Free(label) => label.as_str(),
        })
        .x_label_formatter(&|x| {
            if *x >= 1e6 { format!("{:.1}M", x / 1e6) } else { format!("{:.0}k", x / 1e3) }
        })
        .y_label_formatter(&|y| match axis {
            Axis::Percent => format!("{y:.0}"),
            Axis::Free(_) => format!("{y:.2}"),
        })
        .light_line_style(WHITE.mix(0.0))
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(fail)?;
    for (i, b) in bands.iter().enumerate() {
        let colour = Palette99::pick(i).mix(1.0);
        let outline: Vec<(f64, f64)> =
            b.points.iter().map(|p| (p.0, p.3)).chain(b.points.iter().rev().map(|p| (p.0, p.2))).collect();
        chart.draw_series(std::iter::once(Polygon::new(outline, colour.mix(0.18)))).map_err(fail)?;
        chart
            .draw_series(LineSeries::new(b.points.iter().map(|p| (p.0, p.1)), colour.stroke_width(2)))
            .map_err(fail)?
            .label(b.label.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()
        .map_err(fail)?;
    root.present().map_err(fail)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_band_is_the_t_interval_of_the_seeds_clamped() {
        // Two seeds at two evaluations: 20 and 40 (mean 30, sd √200, half-width
        // 12.706 · √200 / √2 = 127.06, clamped to [0, 100]); 50 and 50 (no spread).
        let curves = vec![vec![(0.0, 20.0), (10.0, 50.0)], vec![(0.0, 40.0), (10.0, 50.0), (20.0, 90.0)]];
        let b = band("x".into(), &curves, (0.0, 100.0));
        assert_eq!(b.points, vec![(0.0, 30.0, 0.0, 100.0), (10.0, 50.0, 50.0, 50.0)]);
        // Five seeds, unclamped: t(4) = 2.776.
        let five: Vec<Curve> = [1.0, 2.0, 3.0, 4.0, 5.0].iter().map(|&v| vec![(0.0, v)]).collect();
        let p = band("y".into(), &five, (f64::NEG_INFINITY, f64::INFINITY)).points[0];
        let half = 2.776 * (2.5f64 / 5.0).sqrt();
        assert!(
            (p.1 - 3.0).abs() < 1e-12
                && (p.2 - (3.0 - half)).abs() < 1e-12
                && (p.3 - (3.0 + half)).abs() < 1e-12
        );
        // One seed: no band.
        assert_eq!(band("z".into(), &five[..1], (0.0, 100.0)).points, vec![(0.0, 1.0, 1.0, 1.0)]);
    }
}
