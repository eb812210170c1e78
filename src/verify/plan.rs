//! What would decide the inconclusive rows of a verification: the seeds, the commands
//! and an estimate of their cost, case by case (issue 17: "the honest answer is
//! inconclusive, needs N seeds" — this says which N, for which rows, and how long).
//!
//! Everything here is an extrapolation at the run's own differences and spreads, which
//! move as seeds are added (with 10 seeds a standard deviation is itself uncertain by
//! about ±25 %), so a plan is a budget, not a promise. Three kinds of row:
//! - **native seeds alone decide it** ([`Comparison::seeds_to_decide_b`]): the other side
//!   is a stored reference whose seeds stay as they are; `heapseg verify --seeds CASE=N`
//!   runs only the new native seeds (finished runs are reused);
//! - **both sides need more seeds** ([`Comparison::seeds_to_decide`], per engine): a
//!   stored reference must be extended first (`heapseg reference regenerate … --seeds N`,
//!   which keeps the seeds it holds), a live engine gets them from `--seeds` itself;
//! - **no practical seed count decides it** (`None`: more than
//!   [`MAX_SEEDS_TO_DECIDE`] per engine; the difference lies so close to the margin that
//!   the interval narrows around it without leaving it).
//!
//! Counts are of runs: a box near the toe is empty in some runs, so its row holds fewer
//! values than runs, and the values it needs are scaled by the share of runs that gave
//! one. Costs are the measured wall time per seed of this run's ensembles (for a stored
//! reference, its runs' own times when it was made), times the new seeds, divided by
//! the jobs: native runs are independent, one per job.

use super::{EngineOutcome, Row, Source, Verdict};
use crate::analysis::equivalence::MAX_SEEDS_TO_DECIDE;
use crate::engines::Engine;

/// The first this many native seed counts of a case get a line each; the larger ones
/// share one more line, at the largest count.
const MAX_STEPS: usize = 3;

/// One count of native seeds and the rows it would decide that a smaller count would not.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct NativeStep {
    pub seeds: usize,
    pub rows: Vec<String>,
}

/// Rows that need more seeds of one other engine as well as of native.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct BothSides {
    pub engine: Engine,
    /// Seeds per engine that would decide every one of `rows`.
    pub seeds: usize,
    /// The other engine's seeds today.
    pub held: usize,
    pub stored: bool,
    /// Its wall time per seed (seconds), when known (not in `verify.json`, which does not
    /// depend on the machine's load).
    #[serde(skip)]
    pub seed_s: Option<f64>,
    pub rows: Vec<String>,
}

/// The plan of one case (only cases with an inconclusive row get one).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CasePlan {
    pub case: String,
    pub inconclusive: usize,
    /// Native seeds in this run.
    pub native_seeds: usize,
    /// Native wall time per seed (seconds), when known (not in `verify.json`).
    #[serde(skip)]
    pub native_seed_s: Option<f64>,
    pub native_steps: Vec<NativeStep>,
    pub both_sides: Vec<BothSides>,
    pub on_margin: Vec<String>,
}

fn label(r: &Row) -> String {
    format!("{} vs {}", r.metric, r.engine)
}

/// Wall time per seed of an outcome's ensemble (seconds), when it has runs and a time.
fn seed_time(o: &EngineOutcome) -> Option<f64> {
    let s = o.summary.as_ref()?;
    let n = s.angle_deg.n;
    (n > 0 && s.wall_time_s.is_finite() && s.wall_time_s > 0.0).then(|| s.wall_time_s / n as f64)
}

/// The plan of every case with an inconclusive row, in case order.
pub fn plan(rows: &[Row], outcomes: &[(String, Vec<EngineOutcome>)]) -> Vec<CasePlan> {
    let mut out = Vec::new();
    for (case, outs) in outcomes {
        let undecided: Vec<&Row> = rows
            .iter()
            .filter(|r| {
                &r.case == case
                    && r.engine.is_external()
                    && r.comparison.verdict == Verdict::Inconclusive
            })
            .collect();
        if undecided.is_empty() {
            continue;
        }
        let native = outs.iter().find(|o| o.engine == Engine::Native);
        let runs_of = |e: Engine| outs.iter().find(|o| o.engine == e).map(|o| o.seeds.len());
        let native_seeds = runs_of(Engine::Native).unwrap_or(undecided[0].comparison.seeds[1]);
        let mut by_native: Vec<(usize, String)> = Vec::new();
        let mut by_other: Vec<(Engine, usize, String)> = Vec::new();
        let mut on_margin = Vec::new();
        for r in &undecided {
            let c = &r.comparison;
            match (c.seeds_to_decide_b, c.seeds_to_decide) {
                (Some(b), _) => by_native.push((seeds_for(b, native_seeds, c.seeds[1]), label(r))),
                (None, Some(n)) => {
                    let held = runs_of(r.engine).unwrap_or(c.seeds[0]);
                    let n =
                        seeds_for(n, native_seeds, c.seeds[1]).max(seeds_for(n, held, c.seeds[0]));
                    by_other.push((r.engine, n, label(r)))
                }
                (None, None) => on_margin.push(label(r)),
            }
        }
        let steps: Vec<NativeStep> = fold(by_native)
            .into_iter()
            .map(|(seeds, rows)| NativeStep { seeds, rows })
            .collect();
        let mut both: Vec<BothSides> = Vec::new();
        let mut engines: Vec<Engine> = Vec::new();
        for x in &by_other {
            if !engines.contains(&x.0) {
                engines.push(x.0);
            }
        }
        for e in engines {
            let other = outs.iter().find(|o| o.engine == e);
            // the seeds the other engine holds (a row of a box that some runs left empty
            // counts fewer)
            let held = other.map_or(0, |o| o.seeds.len());
            let items = by_other
                .iter()
                .filter(|x| x.0 == e)
                .map(|x| (x.1, x.2.clone()))
                .collect();
            for (seeds, rows) in fold(items) {
                both.push(BothSides {
                    engine: e,
                    seeds,
                    held,
                    stored: other.is_some_and(|o| o.source != Source::Live),
                    seed_s: other.and_then(seed_time),
                    rows,
                });
            }
        }
        out.push(CasePlan {
            case: case.clone(),
            inconclusive: undecided.len(),
            native_seeds,
            native_seed_s: native.and_then(seed_time),
            native_steps: steps,
            both_sides: both,
            on_margin,
        });
    }
    out
}

/// The runs that give `values` values of a metric, when `runs` runs gave `got` (a box
/// near the toe is empty in some runs, so its row counts fewer values than runs).
fn seeds_for(values: usize, runs: usize, got: usize) -> usize {
    if got == 0 || got >= runs {
        values
    } else {
        (values * runs).div_ceil(got)
    }
}

/// Rows by the seed count that decides each, ascending: one group per count for the first
/// [`MAX_STEPS`] counts, the larger ones in one more group at the largest count.
fn fold(mut items: Vec<(usize, String)>) -> Vec<(usize, Vec<String>)> {
    items.sort();
    let mut out: Vec<(usize, Vec<String>)> = Vec::new();
    for (n, l) in items {
        let full = out.len() > MAX_STEPS;
        match out.last_mut() {
            Some(g) if g.0 == n || full => {
                g.0 = g.0.max(n);
                g.1.push(l);
            }
            _ => out.push((n, vec![l])),
        }
    }
    out
}

/// ", about 9 min on 2 jobs" for `extra` runs of `seed_s` seconds each, `jobs` at a
/// time; empty without `jobs` (the files, which must not depend on the machine's load).
fn cost(extra: usize, seed_s: Option<f64>, jobs: Option<usize>) -> String {
    let Some(jobs) = jobs else {
        return String::new();
    };
    match seed_s {
        Some(s) if extra > 0 => {
            let t = extra.div_ceil(jobs.max(1)) as f64 * s;
            let t = if t < 90.0 {
                format!("{t:.0} s")
            } else if t < 5400.0 {
                format!("{:.0} min", t / 60.0)
            } else {
                format!("{:.1} h", t / 3600.0)
            };
            format!(
                ", about {t} on {} job{}",
                jobs.max(1),
                if jobs > 1 { "s" } else { "" }
            )
        }
        _ => ", time unknown".into(),
    }
}

/// The plans as text lines (indented by two spaces per level); empty when nothing is
/// inconclusive. With `jobs` (the terminal) each step says what it would cost at the
/// run's wall time per seed; without (`verify.md`, the same for every `--jobs` and load)
/// it does not.
pub fn lines(plans: &[CasePlan], jobs: Option<usize>) -> Vec<String> {
    let mut v = Vec::new();
    if plans.is_empty() {
        return v;
    }
    let total: usize = plans.iter().map(|p| p.inconclusive).sum();
    v.push(format!(
        "To decide the {total} inconclusive row(s), at this run's differences and spreads (an estimate: both move as seeds are added):"
    ));
    for p in plans {
        let per = match (jobs, p.native_seed_s) {
            (Some(_), Some(s)) => format!(", {s:.0} s a seed"),
            _ => String::new(),
        };
        v.push(format!(
            "  {} ({} inconclusive; native {} seeds{per}):",
            p.case, p.inconclusive, p.native_seeds
        ));
        for s in &p.native_steps {
            v.push(format!(
                "    --seeds {}={}: decides {} (+{} native seeds{})",
                p.case,
                s.seeds,
                s.rows.join(", "),
                s.seeds.saturating_sub(p.native_seeds),
                cost(
                    s.seeds.saturating_sub(p.native_seeds),
                    p.native_seed_s,
                    jobs
                )
            ));
        }
        for b in &p.both_sides {
            let native = cost(
                b.seeds.saturating_sub(p.native_seeds),
                p.native_seed_s,
                jobs,
            );
            let first = if b.stored && b.seeds > b.held {
                format!(
                    "`heapseg reference regenerate {} --engines {} --seeds {}` ({} more {} runs{}), then ",
                    p.case,
                    b.engine,
                    b.seeds,
                    b.seeds.saturating_sub(b.held),
                    b.engine,
                    cost(b.seeds.saturating_sub(b.held), b.seed_s, jobs)
                )
            } else {
                String::new()
            };
            v.push(format!(
                "    {} per engine decides {}: {first}--seeds {}={} (+{} native seeds{native})",
                b.seeds,
                b.rows.join(", "),
                p.case,
                b.seeds,
                b.seeds.saturating_sub(p.native_seeds)
            ));
        }
        if !p.on_margin.is_empty() {
            v.push(format!(
                "    more than {MAX_SEEDS_TO_DECIDE} seeds per engine for {}: the difference lies too close to its margin for seeds to decide",
                p.on_margin.join(", ")
            ));
        }
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::ensemble::EnsembleSummary;
    use crate::analysis::equivalence::{comparison_of, welch_from_stats};
    use crate::analysis::stats::MeanCi;

    fn row(
        case: &str,
        metric: &str,
        e: Engine,
        other: (f64, f64, usize),
        native: (f64, f64, usize),
        margin: f64,
    ) -> Row {
        Row {
            case: case.into(),
            metric: metric.into(),
            engine: e,
            source: Source::Stored,
            value: None,
            native: None,
            comparison: comparison_of(
                welch_from_stats(other, native),
                [other.2, native.2],
                margin,
                false,
            ),
            note: String::new(),
        }
    }

    fn outcome(e: Engine, source: Source, n: usize, wall: f64) -> EngineOutcome {
        let m = MeanCi {
            mean: 30.0,
            ci95: 1.0,
            sd: 1.0,
            n,
        };
        EngineOutcome {
            engine: e,
            version: String::new(),
            source,
            seeds: (1..=n as u64).collect(),
            summary: Some(EnsembleSummary {
                angle_deg: m,
                segregation_index: None,
                fine_fraction: Vec::new(),
                packing_fraction: m,
                wall_time_s: wall,
            }),
            notes: Vec::new(),
            error: None,
            failed: false,
            runs: Vec::new(),
            reused: 0,
        }
    }

    /// The verdict of `other` against `native` (mean, sd, seeds of each) at `margin`.
    fn verdict_at(other: (f64, f64, usize), native: (f64, f64, usize), margin: f64) -> Verdict {
        comparison_of(
            welch_from_stats(other, native),
            [other.2, native.2],
            margin,
            false,
        )
        .verdict
    }

    /// Case 2 of the built-in set as measured on 2026-12-24 (means and sds of its angle
    /// rows): against YADE's 20 stored seeds native seeds alone decide; against LIGGGHTS'
    /// 20 they cannot (its own interval is too wide), so both sides need more; a
    /// difference exactly on its margin is listed as such. Each count the plan names
    /// decides its row at the measured spreads, and one seed fewer does not.
    #[test]
    fn the_plan_names_the_seeds_that_decide_and_they_do() {
        let case = "segregation-slot-case2-ci";
        let (nat, lig, yad) = ((28.97, 1.76), (30.38, 1.88), (29.89, 1.56));
        let native = (nat.0, nat.1, 10);
        let rows = vec![
            row(
                case,
                "angle_of_repose_deg",
                Engine::Liggghts,
                (lig.0, lig.1, 20),
                native,
                2.0,
            ),
            row(
                case,
                "angle_of_repose_deg",
                Engine::Yade,
                (yad.0, yad.1, 20),
                native,
                2.0,
            ),
            row(
                case,
                "segregation_index",
                Engine::Liggghts,
                (0.542, 0.068, 20),
                (0.581, 0.0615, 10),
                0.05,
            ),
            // exactly on the margin (binary-exact numbers)
            row(
                case,
                "packing_fraction",
                Engine::Yade,
                (0.5, 0.01, 20),
                (0.25, 0.01, 10),
                0.25,
            ),
        ];
        assert!(
            rows.iter()
                .all(|r| r.comparison.verdict == Verdict::Inconclusive)
        );
        let outs = vec![(
            case.to_string(),
            vec![
                outcome(Engine::Native, Source::Live, 10, 340.0),
                outcome(Engine::Liggghts, Source::Stored, 20, 1200.0),
                outcome(Engine::Yade, Source::Stored, 20, 6000.0),
            ],
        )];
        let p = plan(&rows, &outs);
        assert_eq!(p.len(), 1);
        let p = &p[0];
        assert_eq!((p.inconclusive, p.native_seeds), (4, 10));
        assert_eq!(p.native_seed_s, Some(34.0));
        assert_eq!(p.on_margin, vec!["packing_fraction vs yade".to_string()]);
        assert_eq!(p.native_steps.len(), 1);
        let s = &p.native_steps[0];
        assert_eq!(s.rows, vec!["angle_of_repose_deg vs yade".to_string()]);
        let y = (yad.0, yad.1, 20);
        assert_eq!(
            verdict_at(y, (nat.0, nat.1, s.seeds), 2.0),
            Verdict::Equivalent
        );
        assert_eq!(
            verdict_at(y, (nat.0, nat.1, s.seeds - 1), 2.0),
            Verdict::Inconclusive
        );
        // LIGGGHTS: one line per count, the angle's first (it needs fewer seeds than I_s)
        assert_eq!(p.both_sides.len(), 2, "{:?}", p.both_sides);
        let b = &p.both_sides[0];
        assert_eq!((b.engine, b.held, b.stored), (Engine::Liggghts, 20, true));
        assert_eq!(b.rows, vec!["angle_of_repose_deg vs liggghts".to_string()]);
        let b2 = &p.both_sides[1];
        assert_eq!(b2.rows, vec!["segregation_index vs liggghts".to_string()]);
        assert!(b2.seeds > b.seeds, "{:?}", p.both_sides);
        assert_eq!(b.seed_s, Some(60.0));
        let n = b.seeds;
        assert_eq!(
            verdict_at((lig.0, lig.1, n), (nat.0, nat.1, n), 2.0),
            Verdict::Equivalent
        );
        assert_eq!(
            verdict_at((lig.0, lig.1, n - 1), (nat.0, nat.1, n - 1), 2.0),
            Verdict::Inconclusive
        );
        let text = lines(std::slice::from_ref(p), Some(2)).join("\n");
        assert!(
            text.contains(&format!(
                "--seeds {case}={}: decides angle_of_repose_deg vs yade",
                s.seeds
            )),
            "{text}"
        );
        assert!(
            text.contains(&format!(
                "heapseg reference regenerate {case} --engines liggghts --seeds {n}"
            )),
            "{text}"
        );
        assert!(text.contains("too close to its margin"), "{text}");
        // 34 s a seed on 2 jobs: the extra native seeds' cost is stated
        let extra = (s.seeds - 10).div_ceil(2) as f64 * 34.0;
        let t = if extra < 90.0 {
            format!("{extra:.0} s")
        } else {
            format!("{:.0} min", extra / 60.0)
        };
        assert!(
            text.contains(&format!(" native seeds, about {t} on 2 jobs)")),
            "{text}"
        );
        // the file's version states no time (it must not depend on the load)
        let file = lines(std::slice::from_ref(p), None).join("\n");
        assert!(
            !file.contains(" on 2 jobs") && !file.contains("a seed)"),
            "{file}"
        );
        assert_eq!(file.lines().count(), text.lines().count());
    }

    #[test]
    fn rows_that_need_the_reference_extended_name_the_regenerate_command() {
        let case = "c";
        // a wide reference side: native seeds alone cannot decide it
        let r = row(
            case,
            "segregation_index",
            Engine::Liggghts,
            (0.55, 0.08, 3),
            (0.56, 0.02, 10),
            0.05,
        );
        assert_eq!(r.comparison.verdict, Verdict::Inconclusive);
        assert_eq!(r.comparison.seeds_to_decide_b, None);
        let n = r.comparison.seeds_to_decide.expect("reachable");
        let outs = vec![(
            case.to_string(),
            vec![
                outcome(Engine::Native, Source::Live, 10, 100.0),
                outcome(Engine::Liggghts, Source::Stored, 3, 300.0),
            ],
        )];
        let p = plan(&[r], &outs);
        assert_eq!(p[0].both_sides.len(), 1);
        let b = &p[0].both_sides[0];
        assert_eq!((b.seeds, b.held, b.stored), (n, 3, true));
        let text = lines(&p, Some(1)).join("\n");
        assert!(
            text.contains(&format!(
                "heapseg reference regenerate {case} --engines liggghts --seeds {n}"
            )),
            "{text}"
        );
    }

    #[test]
    fn a_box_that_some_runs_leave_empty_needs_more_runs_than_values() {
        // 6 of 10 runs gave a value; 12 values need 20 runs
        assert_eq!(seeds_for(12, 10, 6), 20);
        assert_eq!(seeds_for(12, 10, 10), 12);
        assert_eq!(seeds_for(12, 10, 0), 12);
    }

    #[test]
    fn nothing_inconclusive_means_no_plan() {
        let r = row(
            "c",
            "angle_of_repose_deg",
            Engine::Liggghts,
            (30.0, 0.5, 20),
            (30.1, 0.5, 20),
            2.0,
        );
        assert_eq!(r.comparison.verdict, Verdict::Equivalent);
        let outs = vec![(
            "c".to_string(),
            vec![outcome(Engine::Native, Source::Live, 20, 1.0)],
        )];
        assert!(plan(&[r], &outs).is_empty());
        assert!(lines(&[], Some(2)).is_empty());
    }

    #[test]
    fn many_native_counts_fold_into_a_few_steps() {
        let case = "c";
        let outs = vec![(
            case.to_string(),
            vec![
                outcome(Engine::Native, Source::Live, 10, 100.0),
                outcome(Engine::Yade, Source::Stored, 40, 400.0),
            ],
        )];
        let rows: Vec<Row> = (0..8)
            .map(|k| {
                row(
                    case,
                    &format!("fine_fraction_box{:02}", k + 1),
                    Engine::Yade,
                    (0.112 + 0.001 * k as f64, 0.01, 40),
                    (0.10, 0.03 + 0.004 * k as f64, 10),
                    0.03,
                )
            })
            .filter(|r| r.comparison.verdict == Verdict::Inconclusive)
            .collect();
        assert!(rows.len() >= 5, "{} inconclusive", rows.len());
        assert!(
            rows.iter()
                .all(|r| r.comparison.seeds_to_decide_b.is_some())
        );
        let p = plan(&rows, &outs);
        let steps = &p[0].native_steps;
        assert!(steps.len() <= MAX_STEPS + 1, "{steps:?}");
        assert!(
            steps.windows(2).all(|w| w[0].seeds < w[1].seeds),
            "{steps:?}"
        );
        let listed: usize = steps.iter().map(|s| s.rows.len()).sum::<usize>()
            + p[0].both_sides.iter().map(|b| b.rows.len()).sum::<usize>()
            + p[0].on_margin.len();
        assert_eq!(listed, rows.len());
    }
}
