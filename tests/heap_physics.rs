//! End-to-end heap physics on the reduced-scale reference scenes (native DEM → heap
//! analysis), the qualitative results of the report's Section 4.1 that must hold at CI
//! scale:
//!
//! - the angle of repose increases with the rolling friction of glass/glass (Table 3's
//!   trend; the values themselves are the calibration's job: `heapseg calibrate repose`);
//! - a run that ends settled keeps every particle it was fed (the feed tank follows the
//!   heap and never lifts the inflow out of the domain).
//!
//! Two seeds per setting: a single chaotic run proves nothing, and the trend must beat
//! the seed-to-seed spread (both CIs are printed).

use heapseg::analysis::ensemble;
use heapseg::scene;

/// Summary, the particles in each final heap, and how many the feed schedule delivers.
fn ensemble_at(mu_r: f64) -> (ensemble::EnsembleSummary, Vec<usize>, usize) {
    let base = scene::load_any("repose-slot-ci", &[]).unwrap();
    let ov = ensemble::rolling_override(&base, mu_r).unwrap();
    let s = scene::load_any("repose-slot-ci", &[ov]).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let runs = heapseg::verify::ensemble::run_ensemble(
        heapseg::engines::Engine::Native,
        &s,
        2,
        dir.path(),
        Some(1),
        &mut |_| {},
    )
    .unwrap();
    for r in &runs {
        assert_eq!(r.run.stop_reason, "settled", "mu_r {mu_r} seed {}", r.seed);
    }
    let n = runs.iter().map(|r| r.heap.particles).collect();
    let fed = heapseg::model::feed::schedule(&s).unwrap().len();
    (ensemble::summarize(&runs), n, fed)
}

#[test]
fn angle_of_repose_increases_with_rolling_friction() {
    let (lo, n_lo, fed) = ensemble_at(0.1);
    let (hi, n_hi, _) = ensemble_at(0.5);
    println!(
        "mu_r 0.1: {:.2} ± {:.2}°  (particles {n_lo:?});  mu_r 0.5: {:.2} ± {:.2}° (particles {n_hi:?})",
        lo.angle_deg.mean, lo.angle_deg.ci95, hi.angle_deg.mean, hi.angle_deg.ci95
    );
    // Every particle of the feed schedule (908 at the scene's rate and pour time) is in
    // the heap.
    assert!(
        n_lo.iter().chain(&n_hi).all(|&n| n == fed),
        "{n_lo:?} {n_hi:?}"
    );
    let diff = hi.angle_deg.mean - lo.angle_deg.mean;
    let spread = (lo.angle_deg.ci95.powi(2) + hi.angle_deg.ci95.powi(2)).sqrt();
    assert!(
        diff > 0.0 && diff > spread,
        "angle rises by {diff:.2}° with mu_r 0.1 → 0.5, spread {spread:.2}°"
    );
}
