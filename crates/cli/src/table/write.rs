//! Writing a filled table: Markdown, LaTeX, CSV and marl-eval JSON, with the aggregate lines
//! (IQM and its CI per method, P(EVA-Gen > X) or P(A > B) for every pair) and, with `--paper`,
//! the paper's numbers.

use std::collections::BTreeMap;

use evagen::statistics::{iqm, mean_std, probability_of_improvement, stratified_bootstrap_ci};
use evagen::sweep::Sweep;

use super::paper::Paper;
use super::{Cell, suite};

/// A sweep's table with its cells read, ready to be written.
pub(super) struct Filled<'a> {
    /// The sweep whose runs fill it.
    pub sweep: &'a Sweep,
    /// Its methods, in column order.
    pub algos: Vec<String>,
    /// Every (env, method) cell.
    pub cells: BTreeMap<(usize, usize), Cell>,
    /// Whether cells carry their 95% bootstrap CI.
    pub ci: bool,
    /// The evaluation protocol of the final values (greedy or sampled).
    pub protocol: &'a str,
    /// The paper's numbers to print beside ours.
    pub paper: Option<Paper>,
    /// Whether the aggregate gives P(A > B) for every pair of methods, not only EVA-Gen's.
    pub all_pairs: bool,
}

/// `mean ± std` (one seed: the value alone), with `[lo, hi]` when asked.
fn cell_text(xs: &[f64], ci: bool, k: usize) -> String {
    let (mean, std) = mean_std(xs);
    let mut s = match std {
        Some(sd) => format!("{mean:.1} ± {sd:.1}"),
        None => format!("{mean:.1}"),
    };
    if ci && xs.len() > 1 {
        let (lo, hi) = stratified_bootstrap_ci(&[xs.to_vec()], |v| mean_std(v).0, 2000, 0.95, k as u64);
        s.push_str(&format!(" [{lo:.1}, {hi:.1}]"));
    }
    s
}

impl Filled<'_> {
    /// The caption: budget, seeds, protocol, and which cells lack seeds.
    fn caption(&self) -> String {
        let (sweep, cells, protocol) = (self.sweep, &self.cells, self.protocol);
        let want = sweep.seeds.len();
        let short = cells.values().filter(|c| c.seeds.len() < want).count();
        let mut s = format!(
            "`{}`: final {protocol} evaluation, mean ± std over seeds {:?} at {} env steps per run",
            sweep.name, sweep.seeds, sweep.steps
        );
        if short > 0 {
            s.push_str(&format!(
                "; {short} of {} cells have fewer than {want} completed seeds (n shown, – for none)",
                cells.len()
            ));
        }
        if let Some(paper) = &self.paper {
            s.push_str(&format!("; [paper …]: the paper's values, from {}", paper.source.display()));
        }
        s
    }

    /// Every row's cell texts and the index of the best primary value.
    fn rows(&self) -> Vec<(String, Vec<String>, Vec<usize>)> {
        let (sweep, algos, cells, ci) = (self.sweep, &self.algos, &self.cells, self.ci);
        sweep
            .envs
            .iter()
            .enumerate()
            .map(|(e, env)| {
                let (_, m) = suite(env);
                let mut means = Vec::new();
                let texts = (0..algos.len())
                    .map(|a| {
                        let cell = &cells[&(e, a)];
                        let ours = if cell.seeds.is_empty() {
                            "–".to_string()
                        } else {
                            let col = |k: usize| cell.seeds.iter().map(|s| s.2[k]).collect::<Vec<f64>>();
                            means.push((a, mean_std(&col(0)).0));
                            let n = if cell.seeds.len() < sweep.seeds.len() {
                                format!(" (n={})", cell.seeds.len())
                            } else {
                                String::new()
                            };
                            format!(
                                "{} / {}{n}",
                                cell_text(&col(0), ci, e * 100 + a),
                                cell_text(&col(1), ci, e * 100 + a + 50)
                            )
                        };
                        match self.paper.as_ref().and_then(|p| p.text(env, &algos[a])) {
                            Some(theirs) => format!("{ours} [{theirs}]"),
                            None => ours,
                        }
                    })
                    .collect();
                (format!("{env} ({}, {})", m[0].name, m[1].name), texts, best(&means, m[0].higher_is_better))
            })
            .collect()
    }

    /// Per method: the primary metric's (task × seed) scores.
    fn scores(&self) -> Vec<Vec<Vec<f64>>> {
        let (sweep, algos, cells) = (self.sweep, &self.algos, &self.cells);
        (0..algos.len())
            .map(|a| {
                (0..sweep.envs.len()).map(|e| cells[&(e, a)].seeds.iter().map(|s| s.2[0]).collect()).collect()
            })
            .collect()
    }

    /// The aggregate lines: IQM with its CI per method, and P(EVA-Gen > X) or, with
    /// `all_pairs`, P(A > B) for A left of B (one suite's metric direction: the first env's).
    fn aggregate(&self) -> Vec<String> {
        let (sweep, algos) = (self.sweep, &self.algos);
        let per_algo = self.scores();
        let mut lines = Vec::new();
        for (a, s) in algos.iter().zip(&per_algo) {
            let tasks: Vec<Vec<f64>> = s.iter().filter(|t| !t.is_empty()).cloned().collect();
            if tasks.is_empty() {
                lines.push(format!("{a}: no runs"));
                continue;
            }
            let flat: Vec<f64> = tasks.iter().flatten().copied().collect();
            let (lo, hi) = stratified_bootstrap_ci(&tasks, iqm, 2000, 0.95, 7);
            lines.push(format!(
                "{a}: IQM {:.1} [{lo:.1}, {hi:.1}] over {} runs on {} tasks",
                iqm(&flat),
                flat.len(),
                tasks.len()
            ));
        }
        let higher = suite(&sweep.envs[0]).1[0].higher_is_better;
        let eva = algos.iter().position(|a| a == "eva-gen");
        let pairs: Vec<(usize, usize)> = match (self.all_pairs, eva) {
            (true, _) => (0..algos.len()).flat_map(|a| (a + 1..algos.len()).map(move |b| (a, b))).collect(),
            (false, Some(eva)) => (0..algos.len()).filter(|&b| b != eva).map(|b| (eva, b)).collect(),
            (false, None) => Vec::new(),
        };
        for (a, b) in pairs {
            let (x, y) = if higher { (&per_algo[a], &per_algo[b]) } else { (&per_algo[b], &per_algo[a]) };
            if let Some(p) = probability_of_improvement(x, y) {
                lines.push(format!("P({} > {}) = {p:.2}", algos[a], algos[b]));
            }
        }
        lines
    }

    /// The table as Markdown: caption, rows, then the aggregate lines as a list.
    pub(super) fn markdown(&self) -> String {
        let algos = &self.algos;
        let mut s = format!(
            "{}\n\n| env (metrics) | {} |\n|---|{}\n",
            self.caption(),
            algos.join(" | "),
            "---|".repeat(algos.len())
        );
        for (label, texts, best) in self.rows() {
            let texts: Vec<String> = texts
                .into_iter()
                .enumerate()
                .map(|(a, t)| if best.contains(&a) { format!("**{t}**") } else { t })
                .collect();
            s.push_str(&format!("| {label} | {} |\n", texts.join(" | ")));
        }
        s.push('\n');
        for line in self.aggregate() {
            s.push_str(&format!("- {line}\n"));
        }
        s
    }

    /// The table as a LaTeX `table`, the aggregate lines as comments after it.
    pub(super) fn latex(&self) -> String {
        let algos = &self.algos;
        let esc =
            |t: &str| t.replace('%', "\\%").replace('_', "\\_").replace('±', "$\\pm$").replace('–', "--");
        let mut s = format!(
            "\\begin{{table}}[t]\n\\centering\n\\caption{{{}}}\n\\begin{{tabular}}{{l{}}}\n\\hline\nenv (metrics) & {} \\\\\n\\hline\n",
            esc(&self.caption().replace('`', "")),
            "c".repeat(algos.len()),
            algos.iter().map(|a| esc(a)).collect::<Vec<_>>().join(" & ")
        );
        for (label, texts, best) in self.rows() {
            let texts: Vec<String> = texts
                .iter()
                .enumerate()
                .map(|(a, t)| if best.contains(&a) { format!("\\textbf{{{}}}", esc(t)) } else { esc(t) })
                .collect();
            s.push_str(&format!("{} & {} \\\\\n", esc(&label), texts.join(" & ")));
        }
        s.push_str("\\hline\n\\end{tabular}\n\\end{table}\n");
        for line in self.aggregate() {
            s.push_str(&format!("% {line}\n"));
        }
        s
    }

    /// Every (env, metric, method) as a CSV row with its per-seed values.
    pub(super) fn csv(&self) -> String {
        let (sweep, algos, cells) = (self.sweep, &self.algos, &self.cells);
        let mut s = String::from("env,metric,algo,seeds,mean,std,values\n");
        for (e, env) in sweep.envs.iter().enumerate() {
            let (_, m) = suite(env);
            for (a, algo) in algos.iter().enumerate() {
                let cell = &cells[&(e, a)];
                for (k, metric) in m.iter().enumerate() {
                    let xs: Vec<f64> = cell.seeds.iter().map(|s| s.2[k]).collect();
                    let (mean, std) = if xs.is_empty() {
                        (String::new(), String::new())
                    } else {
                        let (mu, sd) = mean_std(&xs);
                        (format!("{mu}"), sd.map_or(String::new(), |v| v.to_string()))
                    };
                    let values: Vec<String> = xs.iter().map(f64::to_string).collect();
                    s.push_str(&format!(
                        "{env},{},{algo},{},{mean},{std},{}\n",
                        metric.name,
                        xs.len(),
                        values.join(";")
                    ));
                }
            }
        }
        s
    }

    /// marl-eval's nesting: suite → task → method → `seed_<k>` → the run's entry
    /// ([`super::marl::run_entry`]: every evaluation step up to the budget and `absolute_metrics`).
    pub(super) fn marl_eval(&self) -> serde_json::Value {
        let (sweep, algos, cells) = (self.sweep, &self.algos, &self.cells);
        let mut root = serde_json::Map::new();
        for (e, env) in sweep.envs.iter().enumerate() {
            let (suite_name, _) = suite(env);
            let task = root.entry(suite_name).or_insert_with(|| serde_json::json!({}));
            let mut methods = serde_json::Map::new();
            for (a, algo) in algos.iter().enumerate() {
                let runs: serde_json::Map<String, serde_json::Value> = cells[&(e, a)]
                    .marl_eval
                    .iter()
                    .map(|(seed, entry)| (format!("seed_{seed}"), entry.clone()))
                    .collect();
                methods.insert(algo.clone(), serde_json::Value::Object(runs));
            }
            task[env.as_str()] = serde_json::Value::Object(methods);
        }
        serde_json::Value::Object(root)
    }
}

/// The methods with the best mean (all of them on a tie at the top), none when every method
/// has the same mean.
fn best(means: &[(usize, f64)], higher_is_better: bool) -> Vec<usize> {
    let key = |m: f64| if higher_is_better { m } else { -m };
    let Some(top) = means.iter().map(|&(_, m)| key(m)).reduce(f64::max) else { return Vec::new() };
    let at_top: Vec<usize> = means.iter().filter(|&&(_, m)| key(m) == top).map(|&(a, _)| a).collect();
    if at_top.len() == means.len() && means.len() > 1 { Vec::new() } else { at_top }
}

#[cfg(test)]
mod tests {
    use super::best;

    #[test]
    fn the_best_are_bold_ties_included_but_not_a_row_where_all_tie() {
        assert_eq!(best(&[(0, 1.0), (1, 3.0), (3, 3.0)], true), vec![1, 3]);
        assert_eq!(best(&[(0, 1.0), (1, 3.0)], false), vec![0], "lower is better (VR_LS)");
        assert_eq!(best(&[(0, 0.0), (2, 0.0)], true), Vec::<usize>::new());
        assert_eq!(best(&[(2, 5.0)], true), vec![2]);
    }
}
