//! Two ensembles of runs of one scene, from any codes, compared metric by metric with the
//! equivalence verdicts of `verify` (`heapseg compare`).
//!
//! `verify` runs its built-in cases itself. A user with runs of their own (a LIGGGHTS
//! ensemble on a cluster, native runs with another rolling model, YADE runs made by hand)
//! asks the same question of them: would the other code give the same answer? Here each
//! side is a list of frames (run directories or files in any format `analyze` reads,
//! gzip-compressed or not); every frame is analysed by the same heap analysis
//! ([`crate::analysis::heap`]) against one scene, and each metric's difference a − b gets
//! the Welch interval, the margin and the verdict of [`crate::analysis::equivalence`]
//! (equivalent / different / inconclusive with the seeds that would decide / not
//! compared), with the margins of `verify` ([`super::Margins`]).
//!
//! # Seeds and the particle accounting
//! A run's seed comes from its `metrics.json` (a `heapseg run` directory, or the
//! directory of a `final.csv`), else from a path component named `seed-<k>` (a stored
//! reference's `seed-<k>.csv.gz`, a directory `seed-3/`), else it is unknown. A stored
//! reference's directory stands for all its seeds, as its `provenance.json` lists them. With a seed
//! the run is accounted like `verify` does: a frame holding fewer particles than the
//! scene feeds for that seed lost particles (none of the slot scenes has an outlet), and
//! it is excluded and reported as a failed run (`keep_lost` keeps it, with a note). Two
//! runs of one side with the same seed are refused: they would count one sample twice.
//!
//! # Pairing
//! `paired` compares the per-seed differences (a and b over the same seeds; a seed is the
//! same feed schedule in every engine here). Both sides must then have every seed known
//! and the same seed set.

use super::Margins;
use crate::analysis::equivalence::{self, Comparison, Verdict};
use crate::analysis::heap::{self, HeapMetrics};
use crate::analysis::stats::MeanCi;
use crate::error::{Error, Result};
use crate::formats::{self, ReadOptions};
use crate::scene::Scene;
use std::path::{Path, PathBuf};

/// One analysed run of a side.
#[derive(Debug, Clone)]
pub struct Member {
    /// As given on the command line.
    pub path: PathBuf,
    pub seed: Option<u64>,
    /// Where the seed came from (`metrics.json`, the path, or nothing).
    pub seed_from: &'static str,
    /// The engine named by `metrics.json`, if any.
    pub engine: Option<String>,
    /// Particles in the frame.
    pub particles: usize,
    /// Particles the scene feeds for the seed (None: seed unknown).
    pub fed: Option<usize>,
    /// The format the frame was read as.
    pub format: String,
    pub heap: HeapMetrics,
}

/// One side of a comparison: its label, the runs in it and those excluded (with why).
#[derive(Debug, Clone)]
pub struct Side {
    pub label: String,
    pub members: Vec<Member>,
    pub excluded: Vec<String>,
    /// Runs kept although they lost particles (`keep_lost`), one line each.
    pub kept_lost: Vec<String>,
}

/// One metric compared: each side's mean with its 95 % interval, and a − b.
#[derive(Debug, Clone)]
pub struct Row {
    pub metric: String,
    pub a: Option<MeanCi>,
    pub b: Option<MeanCi>,
    pub comparison: Comparison,
}

/// The seed a path names: a component `seed-<k>` (also `seed_<k>`, `seed<k>`), the file
/// name up to its first dot, then the directories, innermost first.
pub fn seed_from_path(path: &Path) -> Option<u64> {
    let of = |s: &str| -> Option<u64> {
        let s = s.split('.').next()?;
        let rest = s.strip_prefix("seed")?;
        let rest = rest.strip_prefix(['-', '_']).unwrap_or(rest);
        (!rest.is_empty() && rest.bytes().all(|b| b.is_ascii_digit()))
            .then(|| rest.parse().ok())
            .flatten()
    };
    path.components()
        .rev()
        .filter_map(|c| c.as_os_str().to_str())
        .find_map(of)
}

/// The `metrics.json` of a run: beside a directory's `final.csv`, or beside a file named
/// `final.csv`.
fn metrics_path(path: &Path) -> Option<PathBuf> {
    if path.is_dir() {
        return Some(path.join("metrics.json"));
    }
    (path.file_name()? == "final.csv").then(|| path.with_file_name("metrics.json"))
}

/// Seed and engine from a run's `metrics.json` (None when there is none).
fn run_metadata(path: &Path) -> Result<Option<(u64, String)>> {
    let Some(p) = metrics_path(path).filter(|p| p.is_file()) else {
        return Ok(None);
    };
    let text = std::fs::read_to_string(&p).map_err(|e| Error::io(&p, e))?;
    let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| Error::Parse {
        file: p.display().to_string(),
        line: e.line(),
        message: format!("not JSON: {e}"),
    })?;
    let seed = v.get("seed").and_then(|s| s.as_u64()).ok_or_else(|| {
        Error::Input(format!(
            "{}: key `seed` is missing or not a non-negative integer (a `heapseg run` directory's metrics.json has it)",
            p.display()
        ))
    })?;
    let engine = v
        .get("engine")
        .and_then(|s| s.as_str())
        .unwrap_or("")
        .to_string();
    Ok(Some((seed, engine)))
}

/// Read and analyse the runs of one side against `scene`: each path a run or, when it is
/// a stored reference's directory (it holds `provenance.json`), every seed stored there
/// (each frame checked against its SHA-256; seed, engine and particles fed from the
/// provenance; an imported reference's fed count is unknown).
pub fn load_side(paths: &[PathBuf], scene: &Scene, opts: &ReadOptions) -> Result<Vec<Member>> {
    let mut out = Vec::new();
    for p in paths {
        let prov = p.join(super::reference::PROVENANCE_FILE);
        if p.is_dir() && prov.is_file() {
            let pv = super::reference::read_provenance(&prov)?;
            for r in &pv.runs {
                let frame = super::reference::read_frame(p, r)?;
                let path = p.join(&r.frame);
                let heap = analyse(&frame, scene, &path)?;
                out.push(Member {
                    path,
                    seed: Some(r.seed),
                    seed_from: "provenance.json",
                    engine: Some(pv.engine.name().to_string()),
                    particles: frame.len(),
                    fed: (!pv.imported).then_some(r.particles_fed),
                    format: format!(
                        "stored reference frame ({} {})",
                        pv.engine.name(),
                        pv.engine_version
                    ),
                    heap,
                });
            }
        } else {
            out.push(load_member(p, scene, opts)?);
        }
    }
    Ok(out)
}

fn analyse(frame: &crate::frame::Frame, scene: &Scene, path: &Path) -> Result<HeapMetrics> {
    heap::analyze(frame, scene).map_err(|e| {
        Error::Run(format!(
            "{}: the heap analysis cannot analyse this frame: {e}",
            path.display()
        ))
    })
}

/// Read and analyse one run of a side against `scene`.
pub fn load_member(path: &Path, scene: &Scene, opts: &ReadOptions) -> Result<Member> {
    let loaded = formats::read(path, scene, opts)?;
    let (seed, seed_from, engine) = match run_metadata(path)? {
        Some((s, e)) => (Some(s), "metrics.json", (!e.is_empty()).then_some(e)),
        None => match seed_from_path(path) {
            Some(s) => (Some(s), "path", None),
            None => (None, "unknown", None),
        },
    };
    let heap = analyse(&loaded.frame, scene, &loaded.path)?;
    Ok(Member {
        path: path.to_path_buf(),
        seed,
        seed_from,
        engine,
        particles: loaded.frame.len(),
        fed: seed.map(|s| super::reference::particles_fed(scene, s)),
        format: format!("{} [{}]", loaded.format.name(), loaded.detail),
        heap,
    })
}

/// Build a side from its analysed runs: refuses a seed given twice, and moves runs that
/// lost particles to `excluded` (or, with `keep_lost`, keeps them with a note).
pub fn side(label: &str, members: Vec<Member>, keep_lost: bool) -> Result<Side> {
    if members.is_empty() {
        return Err(Error::Input(format!(
            "side {label}: no runs given (give one or more run directories or frame files)"
        )));
    }
    for (k, m) in members.iter().enumerate() {
        if let Some(s) = m.seed
            && let Some(o) = members[..k].iter().find(|o| o.seed == Some(s))
        {
            return Err(Error::Input(format!(
                "side {label}: seed {s} twice ({} and {}): the runs of an ensemble must have different seeds",
                o.path.display(),
                m.path.display()
            )));
        }
    }
    let mut s = Side {
        label: label.to_string(),
        members: Vec::new(),
        excluded: Vec::new(),
        kept_lost: Vec::new(),
    };
    for m in members {
        match m.fed {
            Some(fed) if m.particles < fed => {
                let msg = format!(
                    "{}: seed {}: {fed} particles fed, {} in the frame, {} lost (outside the domain or never inserted)",
                    m.path.display(),
                    m.seed.unwrap_or_default(),
                    m.particles,
                    fed - m.particles
                );
                if keep_lost {
                    s.kept_lost.push(msg);
                    s.members.push(m);
                } else {
                    s.excluded.push(format!("failed run, excluded: {msg}"));
                }
            }
            _ => s.members.push(m),
        }
    }
    // by seed (unknown seeds last, in the order given)
    s.members.sort_by_key(|m| (m.seed.is_none(), m.seed));
    Ok(s)
}

/// The most sampling boxes any run of these sides has.
fn max_boxes<'a>(sides: impl IntoIterator<Item = &'a Side>) -> usize {
    sides
        .into_iter()
        .flat_map(|s| &s.members)
        .map(|m| m.heap.fine_fraction_profile.len())
        .max()
        .unwrap_or(0)
}

/// The metric names both sides can be compared on, in table order.
fn metric_names(a: &Side, b: &Side) -> Vec<String> {
    let mut names = vec![
        "angle_of_repose_deg".to_string(),
        "packing_fraction".to_string(),
    ];
    let seg = |s: &Side| s.members.iter().any(|m| m.heap.segregation_index.is_some());
    if seg(a) || seg(b) {
        names.push("segregation_index".into());
        let boxes = max_boxes([a, b]);
        names.extend((1..=boxes).map(|k| format!("fine_fraction_box{k:02}")));
    }
    names
}

/// A run's value of `metric` (None: not measured, e.g. an empty box).
pub fn value(m: &HeapMetrics, metric: &str) -> Option<f64> {
    match metric {
        "angle_of_repose_deg" => Some(m.angle_of_repose_deg),
        "packing_fraction" => m.packing_fraction,
        "segregation_index" => m.segregation_index,
        _ => {
            let k: usize = metric.strip_prefix("fine_fraction_box")?.parse().ok()?;
            m.fine_fraction_profile
                .get(k.checked_sub(1)?)
                .copied()
                .flatten()
        }
    }
    .filter(|v| v.is_finite())
}

/// Check that a paired comparison can be made: every seed known, the same seed set.
fn check_paired(a: &Side, b: &Side) -> Result<()> {
    for s in [a, b] {
        if let Some(m) = s.members.iter().find(|m| m.seed.is_none()) {
            return Err(Error::Input(format!(
                "--paired: side {}: {} has no seed (no metrics.json beside it, no `seed-<k>` in its path); a paired comparison matches runs by seed",
                s.label,
                m.path.display()
            )));
        }
    }
    let seeds = |s: &Side| {
        let mut v: Vec<u64> = s.members.iter().filter_map(|m| m.seed).collect();
        v.sort_unstable();
        v
    };
    let (sa, sb) = (seeds(a), seeds(b));
    if sa != sb {
        let only = |x: &[u64], y: &[u64]| -> Vec<u64> {
            x.iter().filter(|s| !y.contains(s)).copied().collect()
        };
        return Err(Error::Input(format!(
            "--paired: the sides' seeds differ: only in {}: {:?}, only in {}: {:?} (after excluding failed runs); a paired comparison needs the same seeds on both sides",
            a.label,
            only(&sa, &sb),
            b.label,
            only(&sb, &sa)
        )));
    }
    Ok(())
}

/// Compare side a with side b, metric by metric (difference a − b), at `margins`.
/// `paired`: per-seed differences (see the module docs); a metric missing from a seed's
/// run on either side then leaves that seed out of that metric.
pub fn compare(a: &Side, b: &Side, margins: &Margins, paired: bool) -> Result<Vec<Row>> {
    if paired {
        check_paired(a, b)?;
    }
    let mut rows = Vec::new();
    for metric in metric_names(a, b) {
        let margin = margins.of(&metric);
        let (va, vb): (Vec<f64>, Vec<f64>) = if paired {
            // a's members are in seed order already ([`side`])
            let mut pairs = Vec::new();
            for m in &a.members {
                let o = b.members.iter().find(|o| o.seed == m.seed);
                if let (Some(x), Some(y)) = (
                    value(&m.heap, &metric),
                    o.and_then(|o| value(&o.heap, &metric)),
                ) {
                    pairs.push((x, y));
                }
            }
            pairs.into_iter().unzip()
        } else {
            let vals = |s: &Side| -> Vec<f64> {
                s.members
                    .iter()
                    .filter_map(|m| value(&m.heap, &metric))
                    .collect()
            };
            (vals(a), vals(b))
        };
        let stat = |v: &[f64]| (!v.is_empty()).then(|| MeanCi::of(v, None));
        rows.push(Row {
            a: stat(&va),
            b: stat(&vb),
            comparison: equivalence::compare(&va, &vb, margin, paired),
            metric,
        });
    }
    Ok(rows)
}

/// The comparison as Markdown: the verdict table, then every run of each side.
pub fn markdown(a: &Side, b: &Side, rows: &[Row], scene: &str) -> String {
    let paired = rows.first().is_some_and(|r| r.comparison.paired);
    let mut s = format!(
        "# heapseg compare: {} against {}\n\nScene `{scene}`; every frame analysed by the same heap analysis. Difference = {} − {}, with its 90 % interval ({}); verdicts as in `heapseg verify` (equivalent: the 90 % interval inside ±margin; different: outside it; inconclusive: neither).\n\n",
        a.label,
        b.label,
        a.label,
        b.label,
        if paired {
            "paired by seed"
        } else {
            "Welch, unpaired"
        }
    );
    s.push_str(&format!(
        "| metric | {} (mean ± 95 % CI) | {} (mean ± 95 % CI) | difference [90 % CI] | margin | verdict | seeds to decide | detects ≥ |\n|---|---|---|---|---|---|---|---|\n",
        a.label, b.label
    ));
    use super::{fmt_difference, fmt_mean_ci as mc, fmt_value as fmt, fmt_verdict};
    for r in rows {
        let c = &r.comparison;
        let diff = fmt_difference(&r.metric, c);
        let verdict = fmt_verdict(c.verdict);
        let decide = match (c.verdict, c.seeds_to_decide) {
            (Verdict::Inconclusive, Some(n)) => format!("{n} per side"),
            (Verdict::Inconclusive, None) => "> 1000 (on the margin)".into(),
            _ => "—".into(),
        };
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} |\n",
            r.metric,
            mc(&r.metric, &r.a),
            mc(&r.metric, &r.b),
            diff,
            fmt(&r.metric, c.margin),
            verdict,
            decide,
            fmt(&r.metric, c.detectable_difference())
        ));
    }
    // a fraction to 3 decimals, `—` when not measured
    let fraction = |v: Option<f64>| v.map(|v| format!("{v:.3}")).unwrap_or_else(|| "—".into());
    for side in [a, b] {
        s.push_str(&format!(
            "\n## {}: {} run(s)\n\n| run | seed | engine | format | particles (fed) | angle, deg | I_s | packing |\n|---|---|---|---|---|---|---|---|\n",
            side.label,
            side.members.len()
        ));
        for m in &side.members {
            let seed = match m.seed {
                Some(k) => format!("{k} ({})", m.seed_from),
                None => "unknown".into(),
            };
            let fed = m.fed.map(|f| format!(" ({f})")).unwrap_or_default();
            s.push_str(&format!(
                "| {} | {seed} | {} | {} | {}{fed} | {:.2} | {} | {} |\n",
                m.path.display(),
                m.engine.as_deref().unwrap_or("—"),
                m.format,
                m.particles,
                m.heap.angle_of_repose_deg,
                fraction(m.heap.segregation_index),
                fraction(m.heap.packing_fraction)
            ));
        }
        for e in side.excluded.iter().chain(&side.kept_lost) {
            s.push_str(&format!("\n- {e}"));
        }
        if !side.kept_lost.is_empty() {
            s.push_str("\n- (kept with --keep-lost)");
        }
        if !(side.excluded.is_empty() && side.kept_lost.is_empty()) {
            s.push('\n');
        }
    }
    s
}

fn num(x: f64) -> serde_json::Value {
    if x.is_finite() {
        serde_json::json!(x)
    } else {
        serde_json::Value::Null
    }
}

fn side_json(s: &Side) -> serde_json::Value {
    serde_json::json!({
        "label": s.label,
        "runs": s.members.iter().map(|m| serde_json::json!({
            "path": m.path.display().to_string(),
            "seed": m.seed,
            "seed_from": m.seed_from,
            "engine": m.engine,
            "format": m.format,
            "particles": m.particles,
            "particles_fed": m.fed,
            "angle_of_repose_deg": num(m.heap.angle_of_repose_deg),
            "segregation_index": m.heap.segregation_index.map(num),
            "packing_fraction": m.heap.packing_fraction.map(num),
            "fine_fraction_profile": m.heap.fine_fraction_profile.iter().map(|v| v.map(num)).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
        "excluded": s.excluded,
        "kept_lost": s.kept_lost,
    })
}

/// `compare.json`: both sides' runs and the rows, in the schema of `verify.json`'s rows
/// (`difference` is a − b; `seeds` is [n_a, n_b]).
pub fn json(a: &Side, b: &Side, rows: &[Row], scene: &str) -> serde_json::Value {
    serde_json::json!({
        "scene": scene,
        "a": side_json(a),
        "b": side_json(b),
        "rows": rows.iter().map(|r| {
            let c = &r.comparison;
            serde_json::json!({
                "metric": r.metric,
                "a_mean": r.a.map(|m| num(m.mean)),
                "b_mean": r.b.map(|m| num(m.mean)),
                "difference": num(c.difference),
                "difference_ci90": [num(c.ci90[0]), num(c.ci90[1])],
                "difference_ci95": [num(c.ci95[0]), num(c.ci95[1])],
                "margin": num(c.margin),
                "verdict": c.verdict.as_str(),
                "seeds": c.seeds,
                "seeds_to_decide": c.seeds_to_decide,
                "detectable_difference": num(c.detectable_difference()),
                "paired": c.paired,
            })
        }).collect::<Vec<_>>(),
    })
}

/// `runs.csv`: one line per run of either side.
pub fn runs_csv(a: &Side, b: &Side) -> String {
    let boxes = max_boxes([a, b]);
    let mut s = String::from(
        "side,path,seed,engine,particles,particles_fed,angle_of_repose_deg,segregation_index,packing_fraction",
    );
    for k in 1..=boxes {
        s.push_str(&format!(",fine_fraction_box{k:02}"));
    }
    s.push('\n');
    let opt = |v: Option<f64>| v.map(|x| format!("{x}")).unwrap_or_default();
    for side in [a, b] {
        for m in &side.members {
            let path = m.path.display().to_string().replace('"', "\"\"");
            s.push_str(&format!(
                "{},\"{path}\",{},{},{},{},{},{},{}",
                side.label,
                m.seed.map(|k| k.to_string()).unwrap_or_default(),
                m.engine.as_deref().unwrap_or(""),
                m.particles,
                m.fed.map(|k| k.to_string()).unwrap_or_default(),
                m.heap.angle_of_repose_deg,
                opt(m.heap.segregation_index),
                opt(m.heap.packing_fraction)
            ));
            for k in 0..boxes {
                s.push(',');
                s.push_str(&opt(m.heap.fine_fraction_profile.get(k).copied().flatten()));
            }
            s.push('\n');
        }
    }
    s
}

/// The fine-fraction profiles of both sides (mean per box, and every run) as an SVG.
pub fn plot_profiles(path: &Path, a: &Side, b: &Side, scene: &str) -> Result<()> {
    use crate::output::plot::{Axes, Series, line_plot};
    let mut series = Vec::new();
    for (c, s) in [a, b].into_iter().enumerate() {
        let boxes = max_boxes([s]);
        let mean: Vec<(f64, f64)> = (0..boxes)
            .filter_map(|k| {
                let v: Vec<f64> = s
                    .members
                    .iter()
                    .filter_map(|m| m.heap.fine_fraction_profile.get(k).copied().flatten())
                    .collect();
                (!v.is_empty()).then(|| ((k + 1) as f64, v.iter().sum::<f64>() / v.len() as f64))
            })
            .collect();
        series.push(
            Series::line_points(
                format!("{}: mean of {} run(s)", s.label, s.members.len()),
                mean,
            )
            .with_color(c),
        );
    }
    for (c, s) in [a, b].into_iter().enumerate() {
        let dx = (c as f64 - 0.5) * 0.16;
        let pts: Vec<(f64, f64)> = s
            .members
            .iter()
            .flat_map(|m| {
                m.heap
                    .fine_fraction_profile
                    .iter()
                    .enumerate()
                    // the sides side by side around each box
                    .filter_map(move |(k, v)| v.map(|v| ((k + 1) as f64 + dx, v)))
            })
            .collect();
        series.push(Series::points(format!("{}: each run", s.label), pts).with_color(c));
    }
    line_plot(
        path,
        &Axes {
            title: format!("{scene}: fine fraction along the heap surface"),
            x_label: "sampling box (1 = heap top)".into(),
            y_label: "fine mass fraction M_j".into(),
            ..Default::default()
        },
        &series,
    )
}
