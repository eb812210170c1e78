//! `heapseg segregation --cases 1,2,3`: the report's DEM segregation runs (Table 1) on
//! the native engine, their fine-fraction profiles along the heap line (Fig. 14) and
//! segregation index against M_i (Fig. 15). The study itself is
//! [`crate::studies::segregation`]; this module parses, shows progress and prints.

use crate::error::Result;
use crate::output::ensure_dir;
use crate::scene;
use crate::studies::segregation::{index_points, run_cases, write_outputs};
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct SegregationArgs {
    /// Table 1 cases to run (1: M_i = 0.01, 2: 0.1, 3: 0.3).
    #[arg(long, value_delimiter = ',', default_value = "1,2,3")]
    pub cases: Vec<u32>,
    /// Run the report's full scale (`segregation-slot-caseN`) instead of the reduced
    /// `-ci` scenes (Table 2 stiffness and ~10 s pours: very long).
    #[arg(long)]
    pub full: bool,
    #[arg(long, default_value_t = 1)]
    pub seeds: usize,
    #[arg(long, default_value = "segregation")]
    pub out: PathBuf,
    /// Threads per run (default: all with one job, 1 with several).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Runs at a time (default: the machine's cores). Finished runs under --out are
    /// reused when the same study runs again.
    #[arg(long)]
    pub jobs: Option<usize>,
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

pub fn run(a: SegregationArgs) -> Result<()> {
    let ov = scene::parse_overrides(&a.set)?;
    super::stop_on_signals()?;
    let ens = crate::verify::ensemble::EnsembleOptions {
        jobs: super::verify::jobs_of(a.jobs)?,
        threads: a.threads,
        reuse: true,
    };
    let pb = if std::io::stderr().is_terminal() {
        let b = ProgressBar::new((a.cases.len() * a.seeds) as u64);
        b.set_style(
            ProgressStyle::with_template(
                "{msg} [{bar:30}] {pos}/{len} runs, {elapsed} (eta {eta})",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        b
    } else {
        ProgressBar::hidden()
    };
    let results = run_cases(&a.cases, a.full, a.seeds, &a.out, &ens, &ov, &mut |name| {
        pb.set_message(name.to_string());
        pb.inc(1)
    })?;
    pb.finish_and_clear();
    for r in &results {
        let st = &r.segregation_index;
        println!(
            "case {} (M_i = {}): I_s = {:.3}{}",
            r.case,
            r.mixing_ratio,
            st.mean,
            if st.n > 1 {
                format!(" ± {:.3} (95 % CI, {} seeds)", st.ci95, st.n)
            } else {
                String::new()
            }
        );
        if let Some(h) = r.heaps.first() {
            let prof: Vec<String> = h
                .fine_fraction_profile
                .iter()
                .map(|v| v.map(|v| format!("{v:.3}")).unwrap_or_else(|| "—".into()))
                .collect();
            println!("  fine fraction, heap top first: {}", prof.join(" "));
        }
        match r.centre_and_toe() {
            Some((centre, toe)) => println!(
                "  near the centre {centre:.3}, near the toe {toe:.3}: fines {} the heap centre",
                if centre > toe {
                    "concentrate near"
                } else {
                    "do NOT concentrate near"
                }
            ),
            None if !r.heaps.is_empty() => println!(
                "  centre against toe: not compared (the first or last third of the boxes holds no particles)"
            ),
            None => {}
        }
    }
    ensure_dir(&a.out)?;
    write_outputs(&a.out, &results)?;
    let pts = index_points(&results);
    if pts.len() > 1 {
        let decreasing = pts.windows(2).all(|w| w[1].1 < w[0].1);
        println!(
            "I_s {} with M_i (the report: higher I_s at lower M_i); wrote {}",
            if decreasing {
                "decreases"
            } else {
                "does NOT decrease monotonically"
            },
            a.out.display()
        );
    }
    Ok(())
}
