//! Running ensembles: one scene over several seeds on one engine, each final frame
//! analysed by the same heap analysis ([`crate::analysis::ensemble`] summarises them).

use crate::analysis::ensemble::SeedRun;
use crate::analysis::{heap, report};
use crate::engines::{Engine, RunOptions};
use crate::error::Result;
use crate::scene::Scene;
use std::path::Path;

/// Run `scene` with seeds `seed0, seed0 + 1, …` (`n` runs) on `engine`, writing each
/// run to `out/seed-<k>/` and its analysis to `out/seed-<k>/analysis/`. `each` is
/// called after every run (for progress bars).
pub fn run_ensemble(
    engine: Engine,
    scene: &Scene,
    n: usize,
    out: &Path,
    threads: Option<usize>,
    each: &mut dyn FnMut(&SeedRun),
) -> Result<Vec<SeedRun>> {
    let mut runs = Vec::with_capacity(n);
    for k in 0..n {
        let seed = scene.run.seed + k as u64;
        let mut s = scene.clone();
        s.run.seed = seed;
        let dir = out.join(format!("seed-{seed}"));
        let mut opts = RunOptions::new(&dir);
        opts.threads = threads;
        opts.vtk = false;
        let result = engine.run(&s, &opts)?;
        crate::engines::write_outputs(&dir, &result)?;
        let hm = heap::analyze(&result.final_frame, &s)?;
        report::write_heap_outputs(
            &dir.join("analysis"),
            &format!("{} seed {seed} ({engine})", s.name),
            &hm,
        )?;
        let r = SeedRun {
            seed,
            run: result.metrics,
            heap: hm,
        };
        each(&r);
        runs.push(r);
    }
    Ok(runs)
}
