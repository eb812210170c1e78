//! Writing the heap analysis of one frame: `metrics.json`, `profile.csv` and a plot of
//! the fine-fraction profile (`profile.svg`), all atomically.

use super::heap::HeapMetrics;
use crate::error::{Error, Result};
use crate::output::plot::{Axes, Series, line_plot};
use crate::output::{AtomicFile, write_json};
use std::io::Write;
use std::path::Path;

/// Write metrics.json, profile.csv and profile.svg for one analysed frame into `dir`.
pub fn write_heap_outputs(dir: &Path, title: &str, m: &HeapMetrics) -> Result<()> {
    crate::output::ensure_dir(dir)?;
    write_json(dir.join("metrics.json"), m)?;
    let path = dir.join("profile.csv");
    let mut f = AtomicFile::create(&path)?;
    let io = |e: std::io::Error| Error::io(&path, e);
    writeln!(
        f,
        "box,s_start_m,s_end_m,s_mid_m,particles,fine_particles,fine_fraction,packing_fraction,in_profile"
    )
    .map_err(io)?;
    for (j, b) in m.boxes.iter().enumerate() {
        writeln!(
            f,
            "{},{:?},{:?},{:?},{},{},{},{:?},{}",
            j + 1,
            b.s_start,
            b.s_end,
            0.5 * (b.s_start + b.s_end),
            b.particles,
            b.fine_particles,
            b.fine_fraction
                .map(|v| format!("{v:?}"))
                .unwrap_or_default(),
            b.packing_fraction,
            // counted in the profile and I_s (enough particles: heap::MIN_BOX_PARTICLES)
            m.fine_fraction_profile.get(j).copied().flatten().is_some()
        )
        .map_err(io)?;
    }
    f.commit()?;
    plot_profiles(
        &dir.join("profile.svg"),
        title,
        &[("measured".to_string(), m)],
    )
}

/// Plot the fine-fraction profiles of several analysed frames against the relative
/// position along the heap line (0 = heap top, 1 = toe), with the feed ratio M_i.
pub fn plot_profiles(path: &Path, title: &str, items: &[(String, &HeapMetrics)]) -> Result<()> {
    let mut series = Vec::new();
    let mut mi = None;
    for (label, m) in items {
        let n = m.fine_fraction_profile.len() as f64;
        let pts: Vec<(f64, f64)> = m
            .fine_fraction_profile
            .iter()
            .enumerate()
            .filter_map(|(j, v)| v.map(|v| ((j as f64 + 0.5) / n, v)))
            .collect();
        series.push(Series::line_points(label.clone(), pts));
        mi = mi.or(m.mixing_ratio);
    }
    if let Some(mi) = mi {
        series.push(Series::line(
            format!("feed M_i = {mi}"),
            vec![(0.0, mi), (1.0, mi)],
        ));
    }
    line_plot(
        path,
        &Axes {
            title: title.to_string(),
            x_label: "position along heap line (0 = top, 1 = toe)".into(),
            y_label: "fine fraction M_j".into(),
            x_range: Some((0.0, 1.0)),
            y_range: None,
        },
        &series,
    )
}
