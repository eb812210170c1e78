//! The report's DEM segregation runs (Table 1 cases 1–3, M_i = 0.01, 0.1, 0.3) on the
//! native engine: an ensemble per case, each heap's fine-fraction profile along the heap
//! line (Fig. 14) and its segregation index (Eqs. 94–95), and I_s against M_i (Fig. 15).
//!
//! The CLI (`heapseg segregation`) parses arguments, shows progress and prints; this
//! module runs the cases and writes `segregation.csv`, `profiles.svg` and
//! `segregation_index.svg`.

use crate::analysis::heap::HeapMetrics;
use crate::analysis::report::plot_profiles;
use crate::analysis::stats::MeanCi;
use crate::error::{Error, Result};
use crate::output::plot::{Axes, Series, line_plot};
use crate::output::write_atomic;
use crate::scene::{self, Override};
use crate::verify::ensemble::{EnsembleOptions, run_native_pool};
use std::path::Path;

/// One Table 1 case: its scene's mixing ratio and every seed's heap.
#[derive(Debug, Clone)]
pub struct CaseResult {
    pub case: u32,
    /// M_i of the case's feed (NaN when the scene's feed has none).
    pub mixing_ratio: f64,
    pub heaps: Vec<HeapMetrics>,
    /// I_s over the seeds (those whose heap had one).
    pub segregation_index: MeanCi,
}

impl CaseResult {
    /// Mean fine fraction over the first and the last third of the boxes of the first
    /// seed's profile (heap centre first): fines "concentrate near the centre" (Fig. 13)
    /// when the first exceeds the second. `None` without a heap, or when either third
    /// has no box with particles (a short heap that does not reach the toe boxes: there
    /// is nothing to compare; an empty third used to read as 0, printed "-0.000").
    pub fn centre_and_toe(&self) -> Option<(f64, f64)> {
        let p = &self.heaps.first()?.fine_fraction_profile;
        let n = p.len();
        let mean = |r: std::ops::Range<usize>| {
            let v: Vec<f64> = p[r].iter().flatten().copied().collect();
            (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
        };
        Some((mean(0..n / 3)?, mean(n - n / 3..n)?))
    }
}

/// The scene name of case `c` (`-ci` unless `full`).
pub fn case_scene(c: u32, full: bool) -> String {
    format!("segregation-slot-case{c}{}", if full { "" } else { "-ci" })
}

/// Run the Table 1 `cases` with `seeds` seeds each into `out/<scene>/seed-<k>/` (runs
/// at a time, threads and the reuse of finished runs from `ens`; all cases' runs in one
/// pool, the longest first); `each` is called after every run.
pub fn run_cases(
    cases: &[u32],
    full: bool,
    seeds: usize,
    out: &Path,
    ens: &EnsembleOptions,
    overrides: &[Override],
    each: &mut dyn FnMut(&str),
) -> Result<Vec<CaseResult>> {
    if let Some(c) = cases.iter().find(|c| !(1..=3).contains(*c)) {
        return Err(Error::Input(format!(
            "--cases {c}: Table 1 has cases 1, 2 and 3"
        )));
    }
    if seeds == 0 {
        return Err(Error::Input("--seeds must be at least 1".into()));
    }
    let mut names = Vec::with_capacity(cases.len());
    let mut scenes = Vec::with_capacity(cases.len());
    for &c in cases {
        let name = case_scene(c, full);
        scenes.push(scene::load_any(&name, overrides)?);
        names.push(name);
    }
    // every case's runs in one pool, the longest (case 3's) first
    let dirs: Vec<_> = names.iter().map(|n| out.join(n)).collect();
    let all = run_native_pool(&scenes, &dirs, seeds, ens, &mut |k, _| each(&names[k]))?;
    let mut results = Vec::with_capacity(cases.len());
    for ((&c, s), runs) in cases.iter().zip(&scenes).zip(all) {
        let mixing_ratio = s
            .feed
            .as_ref()
            .and_then(|f| f.mixing_ratio)
            .unwrap_or(f64::NAN);
        let heaps: Vec<HeapMetrics> = runs.into_iter().map(|r| r.heap).collect();
        let is: Vec<f64> = heaps.iter().filter_map(|h| h.segregation_index).collect();
        results.push(CaseResult {
            case: c,
            mixing_ratio,
            segregation_index: MeanCi::of(&is, None),
            heaps,
        });
    }
    Ok(results)
}

/// (M_i, mean I_s) of the cases that have an I_s, in case order.
pub fn index_points(results: &[CaseResult]) -> Vec<(f64, f64)> {
    results
        .iter()
        .filter(|r| r.segregation_index.n > 0)
        .map(|r| (r.mixing_ratio, r.segregation_index.mean))
        .collect()
}

/// Write `segregation.csv` (one row per case, seed and box), `profiles.svg` (Fig. 14)
/// and `segregation_index.svg` (Fig. 15) to `out`.
pub fn write_outputs(out: &Path, results: &[CaseResult]) -> Result<()> {
    let mut csv =
        String::from("case,mixing_ratio,seed_index,segregation_index,box,fine_fraction\n");
    let mut profiles: Vec<(String, &HeapMetrics)> = Vec::new();
    for r in results {
        for (k, h) in r.heaps.iter().enumerate() {
            for (j, v) in h.fine_fraction_profile.iter().enumerate() {
                csv.push_str(&format!(
                    "{},{},{k},{},{},{}\n",
                    r.case,
                    r.mixing_ratio,
                    h.segregation_index
                        .map(|v| format!("{v:?}"))
                        .unwrap_or_default(),
                    j + 1,
                    v.map(|v| format!("{v:?}")).unwrap_or_default()
                ));
            }
            profiles.push((
                format!("case {} (M_i = {}) seed {k}", r.case, r.mixing_ratio),
                h,
            ));
        }
    }
    write_atomic(out.join("segregation.csv"), csv.as_bytes())?;
    plot_profiles(
        &out.join("profiles.svg"),
        "Fine fraction along the heap line (cf. Fig. 14)",
        &profiles,
    )?;
    line_plot(
        out.join("segregation_index.svg"),
        &Axes {
            title: "Segregation index against initial mixing ratio (cf. Fig. 15)".into(),
            x_label: "initial mixing ratio M_i".into(),
            y_label: "segregation index I_s".into(),
            x_range: None,
            y_range: None,
        },
        &[Series::line_points(
            "heapseg native DEM",
            index_points(results),
        )],
    )?;
    Ok(())
}
