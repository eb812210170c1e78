//! End-to-end heap physics on the reduced-scale reference scenes (native DEM → heap
//! analysis), the qualitative results of the report's Section 4.1 that must hold at CI
//! scale:
//!
//! - the angle of repose increases with the rolling friction of glass/glass (Table 3's
//!   trend; the values themselves are the calibration's job: `heapseg calibrate repose`);
//! - a run that ends settled keeps every particle it was fed (the feed tank follows the
//!   heap and never lifts the inflow out of the domain).
//!
//! Three seeds per setting: a single chaotic run proves nothing. The claim is that the
//! rise is real at 95 % confidence: the Welch interval of mean(μr 0.5) − mean(μr 0.1)
//! lies above zero. (Until the force-pass rewrite of issue 13 this test required the
//! difference to exceed √(ci95_a² + ci95_b²) of two 2-seed ensembles — two t(1) = 12.7
//! intervals combined — which a seed-to-seed spread of ~2° at μr 0.1 (six seeds: 35.5 to
//! 42.2°, sd 2.2°) defeats by chance whatever the trend; the interval of the difference
//! is the test that matches the claim.)

use heapseg::analysis::ensemble;
use heapseg::scene;

/// Summary, the angle of each seed, the particles in each final heap, and how many the
/// feed schedule delivers.
fn ensemble_at(mu_r: f64) -> (ensemble::EnsembleSummary, Vec<f64>, Vec<usize>, usize) {
    let base = scene::load_any("repose-slot-ci", &[]).unwrap();
    let ov = ensemble::rolling_override(&base, mu_r).unwrap();
    let s = scene::load_any("repose-slot-ci", &[ov]).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let runs = heapseg::verify::ensemble::run_ensemble(
        heapseg::engines::Engine::Native,
        &s,
        3,
        dir.path(),
        Some(1),
        &mut |_| {},
    )
    .unwrap();
    for r in &runs {
        assert_eq!(r.run.stop_reason, "settled", "mu_r {mu_r} seed {}", r.seed);
    }
    let n = runs.iter().map(|r| r.heap.particles).collect();
    let angles = runs.iter().map(|r| r.heap.angle_of_repose_deg).collect();
    let fed = heapseg::model::feed::schedule(&s).unwrap().len();
    (ensemble::summarize(&runs), angles, n, fed)
}

#[test]
fn angle_of_repose_increases_with_rolling_friction() {
    let (lo, a_lo, n_lo, fed) = ensemble_at(0.1);
    let (hi, a_hi, n_hi, _) = ensemble_at(0.5);
    println!(
        "mu_r 0.1: {:.2} ± {:.2}° {a_lo:.2?} (particles {n_lo:?});  mu_r 0.5: {:.2} ± {:.2}° {a_hi:.2?} (particles {n_hi:?})",
        lo.angle_deg.mean, lo.angle_deg.ci95, hi.angle_deg.mean, hi.angle_deg.ci95
    );
    // Every particle of the feed schedule (908 at the scene's rate and pour time) is in
    // the heap.
    assert!(
        n_lo.iter().chain(&n_hi).all(|&n| n == fed),
        "{n_lo:?} {n_hi:?}"
    );
    let w = heapseg::analysis::equivalence::welch(&a_hi, &a_lo).unwrap();
    let ci = w.ci(0.95);
    assert!(
        ci[0] > 0.0,
        "angle rises by {:.2}° with mu_r 0.1 → 0.5; 95 % interval of the rise [{:.2}, {:.2}]°",
        w.difference,
        ci[0],
        ci[1]
    );
}
