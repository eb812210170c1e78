//! Cross-code snapshot: every stored reference of frames (`reference/` and the tiny one
//! in `tests/data/reference/`) re-analysed by today's analysis code, its per-seed
//! metrics (angle, I_s, fine-fraction profile, packing) and its verdict rows against a
//! deterministic native ensemble of the same seed count, in one insta snapshot. Any
//! change to the analysis or the native engine that moves a cross-code comparison shows
//! up as a snapshot diff to review (`cargo insta review`; CI never accepts one).
//!
//! The native ensemble runs only where it is cheap (estimated at most
//! [`NATIVE_BUDGET_S`] s, [`heapseg::verify::live_cost_estimate_s`]): the tiny heap
//! today. A report-scale reference gets its per-seed metrics here and its verdicts from
//! `heapseg verify`; the snapshot says which. Legacy references (`summary.json`
//! only, no frames) have nothing to re-analyse and are listed as such.

use heapseg::engines::Engine;
use heapseg::verify::{self, Case, Margins, reference};
use std::fmt::Write;
use std::path::Path;

/// The tiny heap's 3-seed ensemble is estimated at 28 s; a 5-seed repose-slot-ci one at
/// 80 s, six of them (one per stored reference) at 4.5 min measured: too much for CI.
const NATIVE_BUDGET_S: f64 = 40.0;

/// The scene of a stored case: a label of the built-in set, or `tests/data/<case>.toml`.
fn case_of(label: &str) -> Option<Case> {
    if let Some(c) = verify::default_cases()
        .unwrap()
        .into_iter()
        .find(|c| c.label == label)
    {
        return Some(c);
    }
    let p = format!("tests/data/{label}.toml");
    Path::new(&p).exists().then(|| Case {
        label: label.into(),
        scene: heapseg::scene::load(&p, &[]).unwrap(),
    })
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map(|x| format!("{x:.digits$}"))
        .unwrap_or_else(|| "—".into())
}

#[test]
fn stored_references_reanalysed_with_their_verdicts_against_native() {
    let mut text = String::new();
    let mut frames_refs = 0;
    for root in ["reference", "tests/data/reference"] {
        let mut cases: Vec<String> = std::fs::read_dir(root)
            .unwrap()
            .flatten()
            .filter(|e| e.path().is_dir())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n != "scenes")
            .collect();
        cases.sort();
        for label in cases {
            for engine in [Engine::Liggghts, Engine::Yade] {
                let found = reference::find(Path::new(root), &label, engine).unwrap();
                let Some(stored) = found else { continue };
                let reference::Stored::Frames { dir, provenance } = stored else {
                    writeln!(
                        text,
                        "{root}/{label}/{engine}: legacy summary, not re-analysed\n"
                    )
                    .unwrap();
                    continue;
                };
                frames_refs += 1;
                let case = case_of(&label)
                    .unwrap_or_else(|| panic!("{root}/{label}: no scene for this case"));
                assert_eq!(
                    provenance.scene_hash,
                    case.scene.content_hash(),
                    "{}: stale (its scene changed); regenerate it",
                    dir.display()
                );
                let runs = reference::load(&dir, &provenance, &case.scene).unwrap();
                writeln!(
                    text,
                    "{root}/{label}/{engine} ({}, seeds {:?}):",
                    provenance.engine_version, provenance.seeds
                )
                .unwrap();
                for r in &runs {
                    let h = &r.heap;
                    writeln!(
                        text,
                        "  seed {}: angle {:.2}°, I_s {}, packing {} (surface boxes {:.3}), {} particles, profile [{}]",
                        r.seed,
                        h.angle_of_repose_deg,
                        opt(h.segregation_index, 3),
                        opt(h.packing_fraction, 3),
                        h.surface_packing_fraction,
                        h.particles,
                        h.fine_fraction_profile
                            .iter()
                            .map(|v| opt(*v, 3))
                            .collect::<Vec<_>>()
                            .join(", ")
                    )
                    .unwrap();
                }
                let n = runs.len();
                let est = verify::live_cost_estimate_s(Engine::Native, &case.scene, n)
                    .unwrap_or(f64::INFINITY);
                if est > NATIVE_BUDGET_S {
                    writeln!(
                        text,
                        "  verdicts: not in this test (a native ensemble of {n} would take about {:.0} min; `heapseg verify {label}` has them)\n",
                        est / 60.0
                    )
                    .unwrap();
                    continue;
                }
                let tmp = tempfile::tempdir().unwrap();
                let opts = verify::VerifyOptions {
                    engines: vec![Engine::Native, engine],
                    seeds: n,
                    live: false,
                    reference_root: root.into(),
                    out: tmp.path().to_path_buf(),
                    threads: None,
                    jobs: verify::ensemble::default_jobs(),
                    perturb: Vec::new(),
                    live_budget_s: Some(0.0),
                };
                let native = verify::outcome(&case, Engine::Native, &opts, &mut |_| {}).unwrap();
                let other = verify::outcome(&case, engine, &opts, &mut |_| {}).unwrap();
                assert_eq!(other.source, verify::Source::Stored);
                assert!(!native.failed && !other.failed, "{native:?} {other:?}");
                writeln!(
                    text,
                    "  native seeds {:?}: angles [{}]",
                    native.seeds,
                    native
                        .runs
                        .iter()
                        .map(|r| format!("{:.2}", r.angle_deg))
                        .collect::<Vec<_>>()
                        .join(", ")
                )
                .unwrap();
                for row in verify::compare(&label, &[native, other], &Margins::default())
                    .iter()
                    .filter(|r| r.engine == engine)
                {
                    let c = &row.comparison;
                    let d = if row.metric.starts_with("angle") {
                        2
                    } else {
                        3
                    };
                    writeln!(
                        text,
                        "  {}: {} − native = {:.d$} [90 % CI {:.d$}, {:.d$}], margin {}, {}{}",
                        row.metric,
                        engine,
                        c.difference,
                        c.ci90[0],
                        c.ci90[1],
                        c.margin,
                        c.verdict.as_str(),
                        match c.seeds_to_decide {
                            Some(k) if c.verdict == verify::Verdict::Inconclusive =>
                                format!(" ({k} seeds per engine would decide)"),
                            _ => String::new(),
                        }
                    )
                    .unwrap();
                }
                text.push('\n');
            }
        }
    }
    assert!(frames_refs >= 1, "no stored reference of frames found");
    insta::assert_snapshot!("stored_references", text);
}
