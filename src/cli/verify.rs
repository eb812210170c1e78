//! `heapseg verify`: the same scenes on every engine, analysed the same way, with an
//! agreement table; `heapseg reference regenerate`: rewrite the stored references of
//! the external engines from live runs.

use crate::analysis::ensemble::SeedRun;
use crate::engines::{Engine, RunMetrics};
use crate::error::{Error, Result};
use crate::frame::Frame;
use crate::output::plot::{Axes, Series, line_plot};
use crate::output::{ensure_dir, write_atomic, write_json};
use crate::scene::{self, Override};
use crate::verify::ensemble::{self, Event};
use crate::verify::reference::{self, FailedSeed, NewReference};
use crate::verify::{self, Case, EngineOutcome, Prepared, Row, Source, Verdict, VerifyOptions};
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
#[command(
    after_help = "Verdicts per metric: equivalent (90 % CI of the difference inside ±margin), \
different (entirely outside), inconclusive (neither; the table says how many seeds would decide), \
not compared (fewer than 2 seeds, or a scene the other code cannot run: why in the note).\n\nExit codes: 0 every compared row equivalent; 1 any row \
different or any run failed; 3 otherwise (something inconclusive); 2 bad input."
)]
pub struct VerifyArgs {
    /// Scenes (files or built-in names); default: the built-in CI-scale set.
    pub scenes: Vec<String>,
    /// Native seeds per scene (an ensemble; at least 2 for a verdict), and of a live
    /// external engine. A stored reference keeps the seeds it holds (LIGGGHTS 10–20,
    /// YADE 5–10 in the built-in set). The default, 10, is what decides most angle rows of the
    /// built-in set within 15 minutes on 2 cores; with 2 (t = 6.3 at 90 %) none can be.
    /// `CASE=N` (repeatable) gives one case its own count, e.g.
    /// `--seeds segregation-slot-case2-ci=40`, which decides that case's angle rows;
    /// finished runs are reused, so raising a count runs only the new seeds.
    #[arg(long, value_name = "N | CASE=N", default_values_t = [DEFAULT_SEEDS.to_string()])]
    pub seeds: Vec<String>,
    /// Engines to compare (native is always the baseline).
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "native,liggghts,yade"
    )]
    pub engines: Vec<Engine>,
    /// Run external engines live even when a matching stored reference exists.
    #[arg(long)]
    pub live: bool,
    /// Longest live ensemble (estimated seconds) of an external engine that verify starts
    /// when no matching stored reference exists; larger ones are reported unavailable
    /// with the command that stores a reference. 0 = no limit.
    #[arg(long, default_value_t = 600.0)]
    pub live_budget: f64,
    /// Write a Markdown report with plots into this directory.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Where the runs and the tables go.
    #[arg(long, default_value = "verify-out")]
    pub out: PathBuf,
    /// Stored references (default: `reference/`).
    #[arg(long, default_value = "reference")]
    pub reference: PathBuf,
    /// Threads per run (default: the engine's own with one job, 1 with several).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Runs at a time, for every engine (default: the machine's cores). Results do not
    /// depend on it.
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Override scene keys for all engines.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Change a key for one engine only, `ENGINE:KEY=VALUE` ("what if LIGGGHTS had
    /// friction 0.4?"; shows that verify can fail).
    #[arg(
        long = "engine-set",
        alias = "perturb",
        value_name = "ENGINE:KEY=VALUE"
    )]
    pub perturb: Vec<String>,
    /// Equivalence margin of a metric, `METRIC=VALUE` (angle, segregation, fine,
    /// packing; defaults 2°, 0.05, 0.03, 0.02).
    #[arg(long = "margin", value_name = "METRIC=VALUE")]
    pub margin: Vec<String>,
}

#[derive(Debug, clap::Subcommand)]
pub enum ReferenceCmd {
    /// Rewrite stored references of external engines from live runs.
    Regenerate(RegenerateArgs),
    /// Turn a user's own finished runs (one final dump or export per seed, any format
    /// `analyze` reads) into the stored reference of CASE on ENGINE, which `verify` then
    /// compares as its own.
    Import(ImportArgs),
}

#[derive(Debug, clap::Args)]
pub struct ImportArgs {
    /// The case (a label of the built-in set, a scene file or name) the runs are of.
    pub case: String,
    /// The code that made them.
    #[arg(long, value_enum)]
    pub engine: Engine,
    /// One per seed: a particle file, or a run directory holding exactly one (its log
    /// and input script, when there, go into the provenance).
    #[arg(required = true)]
    pub runs: Vec<PathBuf>,
    #[arg(long, default_value = "reference")]
    pub reference: PathBuf,
}

/// Seeds `reference regenerate` gives a reference without `--seeds`, per engine: as many
/// as the engine's cost allows here (LIGGGHTS 20–150 s a run, YADE 2–25 min), since a verify
/// row can only be as sharp as its reference (native seeds are bought with `--seeds`).
pub fn reference_seeds(engine: Engine) -> usize {
    match engine {
        Engine::Liggghts => 20,
        _ => 5,
    }
}

impl RegenerateArgs {
    /// `--seeds`, or [`reference_seeds`] of `engine`.
    pub fn seeds_of(&self, engine: Engine) -> usize {
        self.seeds.unwrap_or_else(|| reference_seeds(engine))
    }
}

#[derive(Debug, clap::Args)]
pub struct RegenerateArgs {
    /// Cases (default: the built-in set).
    pub scenes: Vec<String>,
    /// Seeds per engine and case. Default: 20 for LIGGGHTS (20–150 s a run here) and 5 for
    /// YADE (2–25 min a run); most stored references of the built-in set hold those.
    #[arg(long)]
    pub seeds: Option<usize>,
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "liggghts,yade"
    )]
    pub engines: Vec<Engine>,
    #[arg(long, default_value = "reference")]
    pub reference: PathBuf,
    /// Where the runs go (finished runs there are reused when regenerating again).
    #[arg(long, default_value = "verify-out")]
    pub out: PathBuf,
    /// Threads per run (default: the engine's own with one job, 1 with several).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Write every seed's input and a script that runs them elsewhere instead of running
    /// them here: `--emit slurm DIR` (a job array, `sbatch DIR/job.sbatch`) or `--emit
    /// parallel DIR` (`parallel --jobs N < DIR/jobs.txt`), with `DIR/manifest.json`
    /// holding the `reference import` command that gathers the results.
    #[arg(long, num_args = 2, value_names = ["slurm|parallel", "DIR"])]
    pub emit: Vec<String>,
    /// MPI ranks per emitted LIGGGHTS run (YADE: threads).
    #[arg(long, default_value_t = 1)]
    pub np: usize,
    /// Runs at a time (default: the machine's cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Run every seed again. By default a seed that the stored reference holds from the
    /// same scene, the same deck or script and the same engine version is kept (its frame
    /// would come out the same), so `--seeds 20` on a 10-seed reference runs seeds 11–20.
    #[arg(long)]
    pub fresh: bool,
}

/// `reference regenerate --emit KIND DIR`.
fn emit(a: &RegenerateArgs) -> Result<()> {
    use crate::verify::emit::{EmitKind, emit};
    let kind = match a.emit[0].as_str() {
        "slurm" => EmitKind::Slurm,
        "parallel" => EmitKind::Parallel,
        k => {
            return Err(Error::Input(format!(
                "--emit {k}: must be slurm or parallel"
            )));
        }
    };
    let dir = PathBuf::from(&a.emit[1]);
    let cases = cases(&a.scenes, &[])?;
    for e in &a.engines {
        let d = if a.engines.len() > 1 {
            dir.join(e.name())
        } else {
            dir.clone()
        };
        let m = emit(&cases, *e, a.seeds_of(*e), a.np, kind, &d)?;
        println!(
            "{e}: {} runs in {}; {} {}; afterwards:",
            m.runs.len(),
            d.display(),
            if kind == EmitKind::Slurm {
                "submit with: sbatch"
            } else {
                "run with: parallel --jobs N <"
            },
            m.script.display()
        );
        for c in &m.import {
            println!("  {c}");
        }
    }
    Ok(())
}

fn cases(names: &[String], set: &[Override]) -> Result<Vec<Case>> {
    if names.is_empty() {
        let mut c = verify::default_cases()?;
        if !set.is_empty() {
            for case in &mut c {
                case.scene = scene::load_str(&case.scene.to_toml(), &case.label, set)?;
            }
        }
        return Ok(c);
    }
    let defaults = verify::default_cases()?;
    names
        .iter()
        .map(|n| {
            // A label of the built-in set (e.g. repose-slot-ci-mu0.3) names that case.
            if let Some(c) = defaults.iter().find(|c| &c.label == n) {
                let scene = scene::load_str(&c.scene.to_toml(), &c.label, set)?;
                return Ok(Case {
                    label: c.label.clone(),
                    scene,
                });
            }
            let s = scene::load_any(n, set)?;
            Ok(Case {
                label: s.name.clone(),
                scene: s,
            })
        })
        .collect()
}

/// `--jobs`: at least 1; default the machine's cores.
pub(crate) fn jobs_of(j: Option<usize>) -> Result<usize> {
    match j {
        Some(0) => Err(Error::Input(
            "--jobs 0: must be at least 1 (runs at a time)".into(),
        )),
        Some(n) => Ok(n),
        None => Ok(ensemble::default_jobs()),
    }
}

fn progress(len: u64) -> ProgressBar {
    if !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let b = ProgressBar::new(len);
    b.set_style(
        ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} runs, {elapsed} (eta {eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    b
}

/// Native seeds per case when `--seeds` gives no bare count.
const DEFAULT_SEEDS: usize = 10;

/// `--seeds` values: a count for every case (`N`, at most once; [`DEFAULT_SEEDS`]) and counts
/// for named cases (`CASE=N`), checked against the case labels.
fn seed_plan(values: &[String], labels: &[String]) -> Result<(usize, Vec<(String, usize)>)> {
    let count = |v: &str, what: &str| -> Result<usize> {
        match v.trim().parse::<usize>() {
            Ok(n) if n >= 1 => Ok(n),
            _ => Err(Error::Input(format!(
                "--seeds {what}: expected a whole number of seeds, at least 1"
            ))),
        }
    };
    let mut all = None;
    let mut per: Vec<(String, usize)> = Vec::new();
    for v in values {
        match v.split_once('=') {
            None => {
                if all.is_some() {
                    return Err(Error::Input(format!(
                        "--seeds {v}: a count for every case is given twice; name a case with CASE=N"
                    )));
                }
                all = Some(count(v, v)?);
            }
            Some((case, n)) => {
                let case = case.trim();
                if !labels.iter().any(|l| l == case) {
                    return Err(Error::Input(format!(
                        "--seeds {v}: no case \"{case}\" in this verification; its cases are {}",
                        labels.join(", ")
                    )));
                }
                if per.iter().any(|(c, _)| c == case) {
                    return Err(Error::Input(format!(
                        "--seeds {v}: case \"{case}\" is given twice"
                    )));
                }
                per.push((case.to_string(), count(n, v)?));
            }
        }
    }
    Ok((all.unwrap_or(DEFAULT_SEEDS), per))
}

pub fn run(a: VerifyArgs) -> Result<()> {
    super::stop_on_signals()?;
    let set = scene::parse_overrides(&a.set)?;
    let mut perturb = Vec::new();
    for p in &a.perturb {
        let (e, kv) = p.split_once(':').ok_or_else(|| {
            Error::Input(format!(
                "--engine-set {p}: expected ENGINE:KEY=VALUE, e.g. liggghts:pairs.glass/glass.friction=0.4"
            ))
        })?;
        let e = Engine::from_name(e)?;
        let ov = scene::parse_overrides(&[kv.to_string()])?.remove(0);
        perturb.push((e, ov));
    }
    let mut margins = verify::Margins::default();
    for m in &a.margin {
        margins.set(m)?;
    }
    let cases = cases(&a.scenes, &set)?;
    let labels: Vec<String> = cases.iter().map(|c| c.label.clone()).collect();
    let (seeds, per_case) = seed_plan(&a.seeds, &labels)?;
    let seeds_of = |label: &str| {
        per_case
            .iter()
            .find(|(c, _)| c == label)
            .map_or(seeds, |(_, n)| *n)
    };
    let mut engines = vec![Engine::Native];
    engines.extend(a.engines.iter().filter(|e| e.is_external()).copied());
    let opts = VerifyOptions {
        engines: engines.clone(),
        seeds,
        live: a.live,
        reference_root: a.reference.clone(),
        out: a.out.clone(),
        threads: a.threads,
        jobs: jobs_of(a.jobs)?,
        perturb,
        live_budget_s: (a.live_budget > 0.0).then_some(a.live_budget),
    };
    verify::check_references(&cases, &opts)?;
    ensure_dir(&a.out)?;
    let pb = progress(
        cases
            .iter()
            .map(|c| engines.len() * seeds_of(&c.label))
            .sum::<usize>() as u64,
    );
    // Every case's stored references are loaded and its live ensembles planned first;
    // then all live runs of every case go into one pool, longest first
    // (`ensemble::run_batches`), so no core waits at the end of a case.
    let mut prepared: Vec<Vec<Prepared>> = Vec::with_capacity(cases.len());
    for case in &cases {
        let opts = VerifyOptions {
            seeds: seeds_of(&case.label),
            ..opts.clone()
        };
        let mut outs = Vec::new();
        for e in &engines {
            pb.set_message(format!("{} on {e}", case.label));
            outs.push(verify::prepare(case, *e, &opts, &mut |ev| {
                on_event(&pb, &case.label, *e, ev)
            })?);
        }
        prepared.push(outs);
    }
    let runs: Vec<Result<ensemble::EnsembleRuns>> = {
        // the live ensembles in (case, engine) order, with the labels of their events
        let (labels, batches): (Vec<(&str, Engine)>, Vec<ensemble::Batch>) = cases
            .iter()
            .zip(&prepared)
            .flat_map(|(case, outs)| {
                outs.iter().filter_map(move |p| match p {
                    Prepared::Live(l) => Some(((case.label.as_str(), l.engine), l.batch())),
                    Prepared::Done(_) => None,
                })
            })
            .unzip();
        pb.set_message("live runs".to_string());
        let all =
            ensemble::run_batches(&batches, &verify::ensemble_options(&opts), &mut |b, ev| {
                on_event(&pb, labels[b].0, labels[b].1, ev)
            });
        match all {
            Ok(v) => v.into_iter().map(Ok).collect(),
            // SIGINT/SIGTERM: verify stops (finished runs are kept for the next call)
            Err(e @ Error::Interrupted(_)) => return Err(e),
            // nothing could run (an output directory that cannot be made): every live
            // ensemble reports it
            Err(e) => {
                let msg = e.to_string();
                batches
                    .iter()
                    .map(|_| Err(Error::Run(msg.clone())))
                    .collect()
            }
        }
    };
    let mut all_rows: Vec<Row> = Vec::new();
    let mut all_outcomes: Vec<(String, Vec<EngineOutcome>)> = Vec::new();
    let mut runs = runs.into_iter();
    for (case, outs) in cases.iter().zip(prepared) {
        let mut done = Vec::with_capacity(outs.len());
        for p in outs {
            done.push(match p {
                Prepared::Done(o) => o,
                Prepared::Live(l) => {
                    let r = runs.next().unwrap_or_else(|| {
                        Err(Error::Run("internal: no runs for a live ensemble".into()))
                    });
                    verify::finish(l, r)?
                }
            });
        }
        all_rows.extend(verify::compare(&case.label, &done, &margins));
        all_outcomes.push((case.label.clone(), done));
    }
    pb.finish_and_clear();
    let plans = verify::plan::plan(&all_rows, &all_outcomes);
    let mut md = verify::table_markdown(&all_rows);
    let file_lines = verify::plan::lines(&plans, None);
    if !file_lines.is_empty() {
        md.push_str("\n## To decide the inconclusive rows\n\n```text\n");
        md.push_str(&file_lines.join("\n"));
        md.push_str("\n```\n");
    }
    write_atomic(a.out.join("verify.md"), md.as_bytes())?;
    let json = serde_json::json!({
        "rows": all_rows
            .iter()
            .filter(|r| r.engine.is_external())
            .map(|r| r.json())
            .collect::<Vec<_>>(),
        "to_decide": plans,
    });
    write_json(a.out.join("verify.json"), &json)?;
    write_json(a.out.join("outcomes.json"), &all_outcomes)?;
    print_summary(&all_rows, &all_outcomes);
    for l in verify::plan::lines(&plans, Some(opts.jobs)) {
        println!("{l}");
    }
    if let Some(dir) = &a.report {
        write_report(dir, &md, &all_outcomes)?;
        add_heap_pictures(dir, &a.out, &cases, &all_outcomes)?;
        // DEM vs SLM: Q (and R) fitted to each segregation case (src/slm_fit.rs).
        crate::studies::slm_fit::append_verify_section(dir, &a.out, &cases, &all_outcomes)?;
        println!("report: {}", dir.join("report.md").display());
    }
    let count = |v: Verdict| {
        all_rows
            .iter()
            .filter(|r| r.engine.is_external() && r.comparison.verdict == v)
            .count()
    };
    let (bad, undecided) = (count(Verdict::Different), count(Verdict::Inconclusive));
    let failed: Vec<String> = all_outcomes
        .iter()
        .flat_map(|(c, outs)| {
            outs.iter()
                .filter(|o| o.failed)
                .map(move |o| format!("{c} on {}", o.engine))
        })
        .collect();
    if !failed.is_empty() {
        return Err(Error::Run(format!(
            "{} run(s) failed ({}){}",
            failed.len(),
            failed.join(", "),
            if bad > 0 {
                format!("; {bad} comparison(s) different")
            } else {
                String::new()
            }
        )));
    }
    if bad > 0 {
        return Err(Error::Run(format!(
            "{bad} comparison(s) different (90 % CI of the difference outside its margin); see {}",
            a.out.join("verify.md").display()
        )));
    }
    if undecided > 0 {
        return Err(Error::Inconclusive(format!(
            "{undecided} comparison(s) inconclusive (the 90 % CI straddles the margin: more seeds decide; see the `seeds to decide` column of {})",
            a.out.join("verify.md").display()
        )));
    }
    Ok(())
}

fn print_summary(rows: &[Row], outcomes: &[(String, Vec<EngineOutcome>)]) {
    for (case, outs) in outcomes {
        println!("{case}:");
        for o in outs {
            let src = match o.source {
                Source::Live if o.reused > 0 => format!("live ({} reused)", o.reused),
                Source::Live => "live".into(),
                Source::Stored => "stored".into(),
                Source::StoredLegacy => "stored (legacy summary, not re-analysed)".into(),
                Source::Unavailable => "unavailable".into(),
            };
            match &o.summary {
                Some(s) => {
                    let mut line = format!(
                        "  {:9} {:6} angle {:6.2} ± {:5.2}°",
                        o.engine.name(),
                        src,
                        s.angle_deg.mean,
                        s.angle_deg.ci95
                    );
                    if let Some(is) = s.segregation_index {
                        line.push_str(&format!("  I_s {:.3} ± {:.3}", is.mean, is.ci95));
                    }
                    if s.packing_fraction.n > 0 {
                        line.push_str(&format!("  packing {:.3}", s.packing_fraction.mean));
                    }
                    let [eq, diff, inc, nc] = rows
                        .iter()
                        .filter(|r| {
                            &r.case == case && r.engine == o.engine && o.engine.is_external()
                        })
                        .fold([0; 4], |mut acc, r| {
                            acc[match r.comparison.verdict {
                                Verdict::Equivalent => 0,
                                Verdict::Different => 1,
                                Verdict::Inconclusive => 2,
                                Verdict::NotCompared => 3,
                            }] += 1;
                            acc
                        });
                    if o.engine.is_external() {
                        line.push_str(&format!(
                            "  vs native: {eq} equivalent, {diff} different, {inc} inconclusive, {nc} not compared"
                        ));
                    }
                    println!("{line}");
                }
                None => println!(
                    "  {:9} {:6} {}",
                    o.engine.name(),
                    src,
                    o.error.clone().unwrap_or_default()
                ),
            }
            for n in &o.notes {
                println!("            note: {n}");
            }
        }
    }
}

/// One picture per case of the report: the first native seed's final heap
/// ([`super::view::view`]: a PNG through ParaView, else an SVG side view), appended to
/// `report.md`.
fn add_heap_pictures(
    dir: &std::path::Path,
    runs: &std::path::Path,
    cases: &[Case],
    outcomes: &[(String, Vec<EngineOutcome>)],
) -> Result<()> {
    let mut md = String::from(
        "## Final heaps (native, first seed)

",
    );
    let mut any = false;
    for (case, outs) in outcomes {
        let Some(seed) = outs
            .iter()
            .find(|o| o.engine == Engine::Native)
            .and_then(|o| o.seeds.first())
        else {
            continue;
        };
        let run = crate::verify::ensemble::seed_dir(&runs.join(case).join("native"), *seed);
        if !run.join("final.csv").is_file() {
            continue;
        }
        let species: Vec<String> = cases
            .iter()
            .find(|c| &c.label == case)
            .map(|c| c.scene.species.iter().map(|s| s.name.clone()).collect())
            .unwrap_or_default();
        let target = dir.join(format!("heap-{case}.png"));
        let pic = match super::view::view(&run, Some(&target), &species, false) {
            Ok(p) => p,
            // ParaView present but failing must not cost the verification: fall back.
            Err(e) => {
                eprintln!("note: {case}: ParaView picture failed ({e}); drawing an SVG");
                super::view::view(&run, Some(&target.with_extension("svg")), &species, true)?
            }
        };
        let name = pic
            .path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        md.push_str(&format!(
            "### {case} (seed {seed})

![{case}]({name})

"
        ));
        any = true;
    }
    if any {
        let path = dir.join("report.md");
        let mut text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
        text.push_str(&md);
        write_atomic(&path, text.as_bytes())?;
    }
    Ok(())
}

fn write_report(
    dir: &std::path::Path,
    table: &str,
    outcomes: &[(String, Vec<EngineOutcome>)],
) -> Result<()> {
    ensure_dir(dir)?;
    let mut md = String::from("# heapseg cross-code verification\n\n");
    md.push_str("Each engine ran the same scene as an ensemble over seeds; every final frame was analysed by the same code. ");
    md.push_str("Verdicts: `equivalent` when the 90 % CI of the difference (Welch) lies inside ±margin, `different` when it lies entirely outside, `inconclusive` otherwise — see `src/verify/mod.rs`.\n\n");
    // Profiles per case.
    for (case, outs) in outcomes {
        let series: Vec<Series> = outs
            .iter()
            .filter_map(|o| {
                let s = o.summary.as_ref()?;
                s.segregation_index?;
                let n = s.fine_fraction.len() as f64;
                Some(Series::line_points(
                    format!("{} ({:?})", o.engine, o.source),
                    s.fine_fraction
                        .iter()
                        .enumerate()
                        .filter_map(|(j, v)| v.map(|v| ((j as f64 + 0.5) / n, v.mean)))
                        .collect(),
                ))
            })
            .collect();
        if !series.is_empty() {
            let name = format!("profile-{case}.svg");
            line_plot(
                dir.join(&name),
                &Axes {
                    title: format!("Fine fraction along the heap line: {case}"),
                    x_label: "position along heap line (0 = top, 1 = toe)".into(),
                    y_label: "fine fraction M_j".into(),
                    x_range: Some((0.0, 1.0)),
                    y_range: None,
                },
                &series,
            )?;
            md.push_str(&format!("## {case}\n\n![profile]({name})\n\n"));
        }
    }
    // Angle against μr for repose cases.
    let mut by_engine: std::collections::BTreeMap<String, Vec<(f64, f64)>> = Default::default();
    let mut is_by_engine: std::collections::BTreeMap<String, Vec<(f64, f64)>> = Default::default();
    for (case, outs) in outcomes {
        for o in outs {
            let Some(s) = &o.summary else { continue };
            if let Some(mu) = case.split("-mu").nth(1).and_then(|m| m.parse::<f64>().ok()) {
                by_engine
                    .entry(o.engine.name().to_string())
                    .or_default()
                    .push((mu, s.angle_deg.mean));
            }
            if let (Some(is), Some(c)) = (
                s.segregation_index,
                case.strip_prefix("segregation-slot-case"),
            ) {
                let mi = match c.chars().next() {
                    Some('1') => 0.01,
                    Some('2') => 0.1,
                    Some('3') => 0.3,
                    _ => continue,
                };
                is_by_engine
                    .entry(o.engine.name().to_string())
                    .or_default()
                    .push((mi, is.mean));
            }
        }
    }
    if !by_engine.is_empty() {
        let mut series: Vec<Series> = by_engine
            .into_iter()
            .map(|(e, p)| Series::line_points(e, p))
            .collect();
        series.push(Series::points(
            "Table 3 (report)",
            crate::studies::calibrate::TABLE3.to_vec(),
        ));
        line_plot(
            dir.join("repose.svg"),
            &Axes {
                title: "Angle of repose against rolling friction".into(),
                x_label: "μr".into(),
                y_label: "angle of repose (°)".into(),
                x_range: None,
                y_range: None,
            },
            &series,
        )?;
        md.push_str("## Angle of repose\n\n![repose](repose.svg)\n\n");
    }
    if !is_by_engine.is_empty() {
        let series: Vec<Series> = is_by_engine
            .into_iter()
            .map(|(e, p)| Series::line_points(e, p))
            .collect();
        line_plot(
            dir.join("segregation_index.svg"),
            &Axes {
                title: "Segregation index against M_i (cf. Fig. 15)".into(),
                x_label: "initial mixing ratio M_i".into(),
                y_label: "I_s".into(),
                x_range: None,
                y_range: None,
            },
            &series,
        )?;
        md.push_str("## Segregation index\n\n![Is](segregation_index.svg)\n\n");
    }
    md.push_str("## Agreement table\n\n");
    md.push_str(table);
    write_atomic(dir.join("report.md"), md.as_bytes())
}

pub fn regenerate(cmd: ReferenceCmd) -> Result<()> {
    let a = match cmd {
        ReferenceCmd::Regenerate(a) => a,
        ReferenceCmd::Import(a) => return import(a),
    };
    if a.seeds == Some(0) {
        return Err(Error::Input("--seeds must be at least 1".into()));
    }
    if !a.emit.is_empty() {
        return emit(&a);
    }
    if a.engines.contains(&Engine::Native) {
        return Err(Error::Input(
            "reference regenerate --engines native: references are of the external codes (liggghts, yade); native always runs live".into(),
        ));
    }
    let jobs = jobs_of(a.jobs)?;
    let cases = cases(&a.scenes, &[])?;
    super::stop_on_signals()?;
    let pb =
        progress((cases.len() * a.engines.iter().map(|e| a.seeds_of(*e)).sum::<usize>()) as u64);
    let date = reference::utc_now();
    let command = command_line();
    let mut failures = Vec::new();
    // each engine's installed version, asked once (it starts the program), for keeping
    // stored seeds
    let versions: Vec<Option<String>> = a
        .engines
        .iter()
        .map(|e| (!a.fresh).then(|| e.installed_version()).flatten())
        .collect();
    // Every (case, engine) is planned first (stored seeds kept, the rest to run); then
    // all runs go into one pool, the longest first (`ensemble::run_batches`), and each
    // reference is written from its runs.
    let mut plans: Vec<RegenPlan> = Vec::new();
    for (c, case) in cases.iter().enumerate() {
        for (e, version) in a.engines.iter().zip(&versions) {
            pb.set_message(format!("{} on {e}", case.label));
            if !e.available() {
                pb.inc(a.seeds_of(*e) as u64);
                say(
                    &pb,
                    format!("{} / {e}: not stored: {e} is not installed", case.label),
                );
                continue;
            }
            let dir = a.out.join(&case.label).join(e.name());
            let seeds = ensemble::seeds_of(&case.scene, a.seeds_of(*e));
            let scene_hash = case.scene.content_hash();
            let fingerprint = e.input_fingerprint(&case.scene);
            let from_ref = if a.fresh {
                reference::Kept::default()
            } else {
                reference::keepable(
                    &a.reference,
                    &case.label,
                    *e,
                    &scene_hash,
                    fingerprint.as_deref(),
                    version.as_deref(),
                    &seeds,
                )?
            };
            for w in &from_ref.not_kept {
                say(&pb, format!("{} / {e}: {w}", case.label));
            }
            if !from_ref.runs.is_empty() {
                pb.inc(from_ref.runs.len() as u64);
                say(
                    &pb,
                    format!(
                        "{} / {e}: keeping stored seeds {:?} (same scene, inputs and {e} version; --fresh runs them again)",
                        case.label,
                        from_ref.runs.iter().map(|r| r.0).collect::<Vec<_>>()
                    ),
                );
            }
            let todo: Vec<u64> = seeds
                .iter()
                .copied()
                .filter(|s| !from_ref.runs.iter().any(|r| r.0 == *s))
                .collect();
            plans.push(RegenPlan {
                case: c,
                engine: *e,
                dir,
                todo,
                from_ref,
                scene_hash,
                fingerprint,
            });
        }
    }
    let eo = ensemble::EnsembleOptions {
        jobs,
        threads: a.threads,
        reuse: true,
    };
    let batches: Vec<ensemble::Batch> = plans
        .iter()
        .map(|p| ensemble::Batch {
            engine: p.engine,
            scene: &cases[p.case].scene,
            seeds: &p.todo,
            out: &p.dir,
        })
        .collect();
    let all = ensemble::run_batches(&batches, &eo, &mut |k, ev| {
        let p = &plans[k];
        on_event(&pb, &cases[p.case].label, p.engine, ev)
    })?;
    drop(batches);
    for (p, ens) in plans.into_iter().zip(all) {
        let RegenPlan {
            case,
            engine,
            dir,
            from_ref,
            scene_hash,
            fingerprint,
            ..
        } = p;
        let (case, e) = (&cases[case], &engine);
        let mut failed: Vec<FailedSeed> = ens
            .failed
            .iter()
            .map(|f| FailedSeed {
                seed: f.seed,
                reason: f.error.to_string(),
            })
            .collect();
        let (kept, lost) = verify::account_particles(&case.scene, ens.runs);
        failed.extend(
            lost.into_iter()
                .map(|(seed, reason)| FailedSeed { seed, reason }),
        );
        failed.sort_by_key(|f| f.seed);
        for f in &failed {
            failures.push(format!("{} / {e} seed {}", case.label, f.seed));
            // why, on one line (a run's log tail went to the progress output already)
            say(
                &pb,
                format!(
                    "{} / {e}: {}",
                    case.label,
                    f.reason.lines().next().unwrap_or_default()
                ),
            );
        }
        if kept.is_empty() && from_ref.runs.is_empty() {
            say(
                &pb,
                format!(
                    "{} / {e}: not stored: no run finished with all its particles",
                    case.label
                ),
            );
            continue;
        }
        let mut runs: Vec<(u64, RunMetrics, Frame)> = from_ref.runs;
        for r in kept {
            let f = Frame::read_csv(ensemble::seed_dir(&dir, r.seed).join("final.csv"))?;
            runs.push((r.seed, r.run, f));
        }
        runs.sort_by_key(|r| r.0);
        let version = runs
            .first()
            .map(|r| r.1.engine_version.clone())
            .unwrap_or_default();
        let nr = NewReference {
            case: case.label.clone(),
            engine: *e,
            engine_version: version,
            scene_hash,
            input_fingerprint: fingerprint,
            command: command.clone(),
            date: date.clone(),
            failed,
            notes: from_ref.notes,
            imported: false,
        };
        let p = reference::write(&a.reference, &nr, &case.scene, &runs)?;
        let bytes: u64 = p
            .runs
            .iter()
            .filter_map(|r| {
                std::fs::metadata(
                    verify::reference_dir(&a.reference, &case.label, *e).join(&r.frame),
                )
                .ok()
            })
            .map(|m| m.len())
            .sum();
        say(
            &pb,
            format!(
                "{} / {e}: stored {} seed(s) as frames in {} ({:.0} kB){}",
                case.label,
                p.runs.len(),
                verify::reference_dir(&a.reference, &case.label, *e).display(),
                bytes as f64 / 1e3,
                if p.failed.is_empty() {
                    String::new()
                } else {
                    format!(
                        "; {} seed(s) failed and are not stored: {:?}",
                        p.failed.len(),
                        p.failed.iter().map(|f| f.seed).collect::<Vec<_>>()
                    )
                }
            ),
        );
    }
    pb.finish_and_clear();
    if !failures.is_empty() {
        return Err(Error::Run(format!(
            "{} run(s) failed and were not stored ({}); run the same command again to retry only those",
            failures.len(),
            failures.join(", ")
        )));
    }
    Ok(())
}

/// One (case, engine) of `reference regenerate`: where its runs go, the seeds to run and
/// the stored seeds kept.
struct RegenPlan {
    case: usize,
    engine: Engine,
    dir: PathBuf,
    todo: Vec<u64>,
    from_ref: reference::Kept,
    scene_hash: String,
    fingerprint: Option<String>,
}

/// The command line as typed, for the provenance (`heapseg` for the program).
fn command_line() -> String {
    std::iter::once("heapseg".to_string())
        .chain(std::env::args().skip(1))
        .collect::<Vec<_>>()
        .join(" ")
}

/// Advance the bar for an ensemble's event; without a terminal, say which run finished
/// (case, engine, seed, wall time, angle) so that a long verification is never silent.
/// Reuse and failures are said on a terminal too.
fn on_event(pb: &ProgressBar, case: &str, engine: Engine, ev: Event) {
    match ev {
        Event::Plan {
            reused,
            to_run,
            jobs,
        } => {
            if reused > 0 {
                say(
                    pb,
                    format!(
                        "{case} / {engine}: reusing {reused} finished run(s), running {to_run}{}",
                        if to_run > 1 {
                            format!(" ({jobs} at a time)")
                        } else {
                            String::new()
                        }
                    ),
                );
            } else if pb.is_hidden() && to_run > 0 {
                eprintln!("{case} / {engine}: running {to_run} run(s), {jobs} at a time");
            }
        }
        Event::Reused(r) => {
            pb.inc(1);
            if pb.is_hidden() {
                eprintln!(
                    "reused: {case} {engine} seed {} (ran earlier in {:.1} s): angle {:.2}°, {} particles",
                    r.seed, r.run.wall_time_s, r.heap.angle_of_repose_deg, r.run.particles
                );
            }
        }
        Event::Finished(r) => {
            pb.inc(1);
            if pb.is_hidden() {
                eprintln!(
                    "finished: {case} {engine} seed {} in {:.1} s: angle {:.2}°, {} particles",
                    r.seed, r.run.wall_time_s, r.heap.angle_of_repose_deg, r.run.particles
                );
            }
        }
        Event::Failed { seed, error } => {
            pb.inc(1);
            say(
                pb,
                format!("failed: {case} {engine} seed {seed} (the ensemble goes on): {error}"),
            );
        }
        Event::Stored { seeds } => pb.inc(seeds as u64),
    }
}

/// A line for the user: above the progress bar on a terminal, on stderr otherwise (a
/// hidden bar drops its printlns).
fn say(pb: &ProgressBar, msg: String) {
    if pb.is_hidden() {
        eprintln!("{msg}");
    } else {
        pb.println(msg);
    }
}

/// The particle file of one imported run: `path` itself, or the one file in the
/// directory (or its `post/`) whose format heapseg recognises.
fn run_file(path: &std::path::Path) -> Result<PathBuf> {
    if !path.is_dir() {
        if !path.exists() {
            return Err(Error::Input(format!(
                "{}: no such file or directory",
                path.display()
            )));
        }
        return Ok(path.to_path_buf());
    }
    let mut found = Vec::new();
    for d in [path.to_path_buf(), path.join("post")] {
        let Ok(rd) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in rd.flatten() {
            let p = e.path();
            if !p.is_file() {
                continue;
            }
            let mut head = vec![0u8; 256];
            let n = std::fs::File::open(&p)
                .and_then(|mut f| std::io::Read::read(&mut f, &mut head))
                .unwrap_or(0);
            let head = String::from_utf8_lossy(&head[..n]);
            if crate::formats::detect(&head).is_some() {
                found.push(p);
            }
        }
    }
    found.sort();
    match found.len() {
        1 => Ok(found.remove(0)),
        0 => Err(Error::Input(format!(
            "{}: holds no particle file heapseg recognises (dump custom, VTK, YADE export, heapseg CSV); give the file itself",
            path.display()
        ))),
        _ => Err(Error::Input(format!(
            "{}: holds {} particle files ({}); give the final one of the run itself",
            path.display(),
            found.len(),
            found
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ))),
    }
}

/// The engine version a log beside the run states, and the input script there (name and
/// SHA-256), for the provenance.
fn run_context(dir: &std::path::Path, engine: Engine) -> (Option<String>, Vec<String>) {
    use sha2::Digest;
    let mut version = None;
    let mut scripts = Vec::new();
    let Ok(rd) = std::fs::read_dir(dir) else {
        return (None, scripts);
    };
    let mut files: Vec<PathBuf> = rd
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.is_file())
        .collect();
    files.sort();
    for p in files {
        let name = p
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let is_script = match engine {
            Engine::Liggghts => name.starts_with("in.") || name.ends_with(".in"),
            Engine::Yade => name.ends_with(".py"),
            Engine::Native => name.ends_with(".toml"),
        };
        let Ok(bytes) = std::fs::read(&p) else {
            continue;
        };
        if is_script {
            let h = sha2::Sha256::digest(&bytes);
            let hex: String = h.iter().map(|b| format!("{b:02x}")).collect();
            scripts.push(format!("{} (sha256 {hex})", p.display()));
        }
        if version.is_none() && (name.contains("log") || name.ends_with(".txt")) {
            let text = String::from_utf8_lossy(&bytes);
            version = text.lines().find_map(|l| {
                let l = l.trim();
                if let Some(r) = l.strip_prefix("LIGGGHTS (Version ") {
                    return r
                        .split(',')
                        .next()
                        .map(|v| v.trim_end_matches(')').to_string());
                }
                l.strip_prefix("Yade version:")
                    .or_else(|| l.strip_prefix("Welcome to Yade"))
                    .map(|v| v.trim().to_string())
                    .filter(|v| !v.is_empty())
            });
        }
    }
    (version, scripts)
}

fn import(a: ImportArgs) -> Result<()> {
    if a.engine == Engine::Native {
        return Err(Error::Input(
            "reference import --engine native: references are of external codes (liggghts, yade)"
                .into(),
        ));
    }
    let case = cases(std::slice::from_ref(&a.case), &[])?.remove(0);
    let mut runs = Vec::new();
    let mut frames = Vec::new();
    let mut imported = Vec::new();
    let mut versions = Vec::new();
    for (k, r) in a.runs.iter().enumerate() {
        let file = run_file(r)?;
        let dir = if r.is_dir() {
            r.clone()
        } else {
            file.parent().map(PathBuf::from).unwrap_or_default()
        };
        let (version, scripts) = run_context(&dir, a.engine);
        let loaded = crate::formats::read(&file, &case.scene, &Default::default())?;
        let mut heap = crate::analysis::heap::analyze(&loaded.frame, &case.scene).map_err(|e| {
            Error::Input(format!("{}: cannot analyse the heap: {e}", file.display()))
        })?;
        heap.input_format = Some(format!("{} [{}]", loaded.format.name(), loaded.detail));
        heap.notes = loaded.notes.clone();
        println!(
            "{}: {} [{}], {} particles, angle {:.2}°",
            file.display(),
            loaded.format.name(),
            loaded.detail,
            loaded.frame.len(),
            heap.angle_of_repose_deg
        );
        for n in &loaded.notes {
            println!("  note: {n}");
        }
        let v = version
            .clone()
            .unwrap_or_else(|| format!("{} (version not found in a log)", a.engine));
        versions.push(v.clone());
        let mut run = crate::engines::base_metrics(a.engine, &v, &case.scene);
        run.particles = loaded.frame.len();
        run.sim_time_s = loaded.frame.time;
        run.stop_reason = "imported".into();
        imported.push(format!(
            "run {}: {} read as {} [{}]{}{}",
            k + 1,
            file.display(),
            loaded.format.name(),
            loaded.detail,
            if scripts.is_empty() {
                String::new()
            } else {
                format!("; input: {}", scripts.join(", "))
            },
            if loaded.notes.is_empty() {
                String::new()
            } else {
                format!("; notes: {}", loaded.notes.join("; "))
            }
        ));
        runs.push(SeedRun {
            seed: k as u64 + 1,
            run,
            heap,
        });
        frames.push(loaded.frame);
    }
    versions.sort();
    versions.dedup();
    let nr = NewReference {
        case: case.label.clone(),
        engine: a.engine,
        engine_version: versions.join(" / "),
        scene_hash: case.scene.content_hash(),
        input_fingerprint: None,
        command: format!(
            "heapseg reference import {} --engine {} {}",
            case.label,
            a.engine,
            a.runs
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(" ")
        ),
        date: reference::utc_now(),
        failed: Vec::new(),
        notes: std::iter::once(format!(
            "imported: {} run(s) made outside heapseg, compared with the heapseg scene of the hash above",
            runs.len()
        ))
        .chain(imported.iter().map(|l| format!("  {l}")))
        .collect(),
        imported: true,
    };
    let stored: Vec<(u64, RunMetrics, Frame)> = runs
        .iter()
        .zip(frames)
        .map(|(r, f)| (r.seed, r.run.clone(), f))
        .collect();
    reference::write(&a.reference, &nr, &case.scene, &stored)?;
    let dir = verify::reference_dir(&a.reference, &case.label, a.engine);
    let summary = crate::analysis::ensemble::summarize(&runs);
    println!(
        "{} / {}: stored {} imported run(s) in {} (angle {:.2} ± {:.2}°)",
        case.label,
        a.engine,
        runs.len(),
        dir.display(),
        summary.angle_deg.mean,
        summary.angle_deg.ci95
    );
    Ok(())
}
