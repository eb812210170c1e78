//! DEM vs SLM fit (src/slm_fit.rs): recovery of a known Q from a synthetic profile made
//! by the SLM itself, and a fit to one real native DEM run.

use heapseg::analysis::stats::MeanCi;
use heapseg::scene::{self, Override};
use heapseg::studies::slm_fit::{self, DemProfile, FitOptions};

/// A small deterministic pseudo-random number in [−1, 1] (LCG), so the noise is fixed.
fn noise(k: u64) -> f64 {
    let x = k
        .wrapping_mul(6_364_136_223_846_793_005)
        .wrapping_add(1_442_695_040_888_963_407);
    ((x >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
}

/// A "DEM" profile made by the SLM at `q_true` with relative noise `rel` (3 % here),
/// on a heap like the CI case's: top 1 mm, toe 38 mm, 29.6°, packing 0.45.
fn synthetic(case: &str, factor: f64, rel: f64) -> (heapseg::scene::Scene, DemProfile, f64) {
    let scene = scene::load_any(case, &[]).unwrap();
    let mut dem = DemProfile {
        boxes: vec![None; 10],
        top_m: 0.001,
        toe_m: 0.038,
        angle_deg: 29.6,
        packing_fraction: 0.45,
        segregation_index: None,
        source: "synthetic".into(),
    };
    let opts = FitOptions::default();
    let map = slm_fit::slm_params(&scene, &dem, &opts).unwrap();
    let q_true = factor * slm_fit::q_eq76(&map);
    let boxes = slm_fit::slm_boxes(&map.params, q_true, opts.velocity_ratio).unwrap();
    let n = 3usize;
    dem.boxes = boxes
        .iter()
        .enumerate()
        .map(|(j, m)| {
            m.map(|m| {
                // standard error = rel × value (at least 0.01 M_i), noise of that size
                let se = (rel * m).max(0.01 * map.params.mixing_ratio);
                let sd = se * (n as f64).sqrt();
                MeanCi {
                    mean: (m + se * noise(j as u64 + 7)).max(0.0),
                    ci95: 4.303 * se,
                    sd,
                    n,
                }
            })
        })
        .collect();
    (scene, dem, q_true)
}

fn recovers(case: &str) {
    let (scene, dem, q_true) = synthetic(case, 3.0, 0.03);
    let opts = FitOptions {
        fit_velocity_ratio: false,
        fit_packing_rate: false,
        shape_fit: false,
        ..FitOptions::default()
    };
    let r = slm_fit::fit(case, &scene, &dem, &opts).unwrap();
    eprintln!("{}", slm_fit::table_markdown(std::slice::from_ref(&r)));
    eprintln!(
        "q_true {q_true:.4e} fit {:.4e} range {:?} – {:?}, solves {}, {:.2} s",
        r.q_fit_m_s, r.q_low_m_s, r.q_high_m_s, r.solves, r.wall_time_s
    );
    assert!(r.failures.is_empty(), "SLM solves failed: {:?}", r.failures);
    let lo = r.q_low_m_s.expect("the range must be bounded below");
    let hi = r.q_high_m_s.expect("the range must be bounded above");
    assert!(
        lo <= q_true && q_true <= hi,
        "true Q {q_true:.4e} outside the fitted range [{lo:.4e}, {hi:.4e}] (fit {:.4e})",
        r.q_fit_m_s
    );
    // A fit to its own model with noise at the size of σ: χ²/ν of order 1, not ≫ 1.
    assert!(r.chi2_per_dof_fit < 5.0, "χ²/ν = {}", r.chi2_per_dof_fit);
    // And it is a fit: the true profile is better than Eq. 76's (3× off).
    assert!(r.chi2_fit <= r.chi2_eq76);
}

#[test]
fn synthetic_profile_recovers_q_case1() {
    recovers("segregation-slot-case1-ci");
}

#[test]
fn synthetic_profile_recovers_q_case3() {
    recovers("segregation-slot-case3-ci");
}

#[test]
fn joint_fit_is_not_worse_than_the_fixed_r_fit() {
    let (scene, dem, _) = synthetic("segregation-slot-case2-ci", 0.5, 0.03);
    let opts = FitOptions {
        fit_packing_rate: false,
        shape_fit: false,
        ..FitOptions::default()
    };
    let r = slm_fit::fit("case2", &scene, &dem, &opts).unwrap();
    let j = r.joint.as_ref().expect("joint fit requested");
    // R = 0.2 is on the joint fit's grid, so the joint minimum is at most the 1D one.
    assert!(
        j.chi2 <= r.chi2_fit * (1.0 + 1e-9) + 1e-9,
        "joint χ² {} vs fixed-R χ² {}",
        j.chi2,
        r.chi2_fit
    );
}

/// One real native DEM run of segregation-slot-case1-ci (the full CI scene: a 0.6 s
/// pour, ~600 particles; tens of seconds in release on one thread).
#[test]
fn fit_to_a_native_dem_run() {
    let ov = |p: &str, v: &str| Override {
        path: p.into(),
        value: toml::Value::String(v.into()),
    };
    let scene = scene::load_any(
        "segregation-slot-case1-ci",
        &[
            ov("pairs.glass/glass.rolling_model", "epsd"),
            ov("pairs.glass/steel.rolling_model", "epsd"),
        ],
    )
    .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let runs = heapseg::verify::ensemble::run_ensemble(
        heapseg::engines::Engine::Native,
        &scene,
        1,
        dir.path(),
        Some(1),
        &mut |_| {},
    )
    .unwrap();
    let dem = DemProfile::from_runs(&runs).unwrap();
    let r = slm_fit::fit(&scene.name, &scene, &dem, &FitOptions::default()).unwrap();
    eprintln!("{}", slm_fit::table_markdown(std::slice::from_ref(&r)));
    assert!(r.q_fit_m_s.is_finite() && r.q_fit_m_s > 0.0);
    assert!(r.q_eq76_m_s.is_finite() && r.q_eq76_m_s > 0.0);
    assert!(
        r.chi2_fit <= r.chi2_eq76,
        "misfit at the fitted Q ({}) above Eq. 76's ({})",
        r.chi2_fit,
        r.chi2_eq76
    );
    // The joint fits include the fixed R and P on their grids: never worse.
    let j = r.joint.as_ref().expect("joint (Q, R) fit");
    assert!(j.chi2 <= r.chi2_fit * (1.0 + 1e-9) + 1e-9);
    assert!(j.velocity_ratio > 0.0 && j.velocity_ratio <= 1.0);
    let jp = r.joint_packing.as_ref().expect("joint (Q, P) fit");
    assert!(jp.chi2 <= r.chi2_fit * (1.0 + 1e-9) + 1e-9);
    assert!(jp.packing_rate_m_s > 0.0);
    let sh = r.shape.as_ref().expect("shape fit");
    assert!(sh.q_m_s.is_finite() && sh.q_m_s > 0.0 && sh.scale > 0.0);
    if r.dem_top_enriched == Some(true) {
        assert_eq!(
            r.slm_top_enriched,
            Some(true),
            "DEM fines are enriched at the top, the fitted SLM's are not"
        );
    }
    // The mapping took the heap from the DEM run.
    let p = &r.mapping.params;
    assert!((p.heap_length - (dem.toe_m - dem.top_m)).abs() < 1e-12);
    assert!((p.mixing_ratio - 0.01).abs() < 1e-9);
    // The report section writes a plot.
    let svg = dir.path().join("fit.svg");
    slm_fit::plot(&svg, &r).unwrap();
    assert!(std::fs::read_to_string(&svg).unwrap().contains("<svg"));
}
