//! Cross-code verification on the tiny repose heap (`tests/data/tiny-repose.toml`, ~680
//! particles): native against live LIGGGHTS.
//!
//! - The native ensemble is deterministic: its rounded summary is an insta snapshot
//!   (a change is a reviewed event: `cargo insta review`, never auto-accepted in CI).
//! - The same scene on both codes must not be reported `different` (with 3 seeds it is
//!   `equivalent` or `inconclusive` at the 2° margin; `verify` exits 0 or 3).
//! - A deliberately mismatched model — LIGGGHTS run with sliding friction 0.1 instead
//!   of 0.5 and no rolling friction between particles — must be reported `different`
//!   (the 90 % CI of the difference entirely outside ±2°), and `verify` exits 1: the test
//!   that shows verify has the power to fail.
//!
//! The LIGGGHTS parts skip only when `liggghts` is absent and `CI` is unset.

mod common;

use assert_cmd::Command;
use heapseg::analysis::ensemble;
use heapseg::engines::Engine;
use heapseg::scene;

const SCENE: &str = "tests/data/tiny-repose.toml";

/// Whether `engine` is installed; under CI a missing engine is a failure, not a skip.
fn engine_or_skip(engine: &str) -> bool {
    common::require(
        Engine::from_name(engine).unwrap().available(),
        engine,
        "verify",
    )
}

/// `heapseg verify SCENE --engines native,ENGINE --seeds 3 --live [extra] --out OUT` must
/// write a live row for the angle and call no row `different` (exit 0: all equivalent,
/// or 3: something inconclusive).
fn assert_live_agreement(engine: &str, out: &std::path::Path, extra: &[&str]) {
    let engines = format!("native,{engine}");
    let ok = Command::cargo_bin("heapseg")
        .unwrap()
        .args([
            "verify",
            SCENE,
            "--engines",
            &engines,
            "--seeds",
            "3",
            "--live",
        ])
        .args(extra)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&ok.stdout);
    println!("{stdout}");
    assert!(
        matches!(ok.status.code(), Some(0) | Some(3)),
        "{stdout}\n{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    let table = std::fs::read_to_string(out.join("verify.md")).unwrap();
    let row = format!("| tiny-repose | angle_of_repose_deg | {engine} | Live |");
    assert!(table.contains(&row), "{table}");
    assert!(!table.contains("DIFFERENT"), "{table}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("verify.json")).unwrap()).unwrap();
    let angle = json["rows"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["metric"] == "angle_of_repose_deg")
        .unwrap();
    assert_eq!(angle["seeds"], serde_json::json!([3, 3]), "{angle}");
    assert!(
        angle["difference_ci90"][0].as_f64().unwrap()
            < angle["difference_ci90"][1].as_f64().unwrap()
    );
}

#[test]
fn native_ensemble_is_deterministic_and_snapshotted() {
    let s = scene::load(SCENE, &[]).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let runs = heapseg::verify::ensemble::run_ensemble(
        heapseg::engines::Engine::Native,
        &s,
        2,
        dir.path(),
        Some(2),
        &mut |_| {},
    )
    .unwrap();
    let again = heapseg::verify::ensemble::run_ensemble(
        Engine::Native,
        &s,
        1,
        &dir.path().join("again"),
        Some(1),
        &mut |_| {},
    )
    .unwrap();
    // Same seed, other thread count: the same heap.
    assert_eq!(
        runs[0].heap.angle_of_repose_deg,
        again[0].heap.angle_of_repose_deg
    );
    let sum = ensemble::summarize(&runs);
    let text = format!(
        "particles: {:?}\nangles: {:?}\nmean angle: {:.2}\npacking: {:.3}\n",
        runs.iter().map(|r| r.heap.particles).collect::<Vec<_>>(),
        runs.iter()
            .map(|r| format!("{:.2}", r.heap.angle_of_repose_deg))
            .collect::<Vec<_>>(),
        sum.angle_deg.mean,
        sum.packing_fraction.mean
    );
    insta::assert_snapshot!("tiny_repose_native", text);
}

#[test]
fn same_scene_agrees_and_a_mismatched_model_disagrees() {
    if !engine_or_skip("liggghts") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    assert_live_agreement("liggghts", &dir.path().join("same"), &[]);

    let out = dir.path().join("perturbed");
    let bad = Command::cargo_bin("heapseg")
        .unwrap()
        .args([
            "verify",
            SCENE,
            "--engines",
            "native,liggghts",
            "--seeds",
            "3",
            "--live",
            "--out",
        ])
        .arg(&out)
        .args([
            "--engine-set",
            "liggghts:pairs.glass/glass.friction=0.1",
            "--engine-set",
            "liggghts:pairs.glass/glass.rolling_friction=0.0",
        ])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&bad.stdout);
    println!("{stdout}");
    assert_eq!(bad.status.code(), Some(1), "{stdout}");
    let table = std::fs::read_to_string(out.join("verify.md")).unwrap();
    // The angle moves by ~10° (native 32.6 ± 2.1°, perturbed 22.0 ± 1.4° when written)
    // against a margin of 2°: the angle row must be different, and say why.
    let rows: Vec<&str> = table
        .lines()
        .filter(|l| l.contains("| liggghts |") && l.contains("**DIFFERENT**"))
        .collect();
    assert!(
        rows.iter().any(|r| r.contains("| angle_of_repose_deg |")),
        "{table}"
    );
    // each row's notes cell names a note written once under the table
    for r in &rows {
        let cell = r.trim_end_matches('|').rsplit('|').next().unwrap().trim();
        assert!(cell.starts_with('[') && cell.ends_with(']'), "{r}");
        let note = table
            .lines()
            .find(|l| l.starts_with(&format!("{cell} ")))
            .unwrap_or_else(|| panic!("no note {cell} under the table:\n{table}"));
        assert!(note.contains("perturbed on purpose"), "{note}");
    }
}

#[test]
fn stored_reference_is_used_when_its_scene_hash_matches_and_refused_when_stale() {
    use heapseg::verify::reference::{self, NewReference};
    use heapseg::verify::{self, Case, Source, VerifyOptions};
    let s = scene::load(SCENE, &[]).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let ndir = dir.path().join("n");
    let runs = heapseg::verify::ensemble::run_ensemble(
        heapseg::engines::Engine::Native,
        &s,
        2,
        &ndir,
        None,
        &mut |_| {},
    )
    .unwrap();
    // The native frames stored as if they were YADE's: a reference of frames.
    let root = dir.path().join("reference");
    let frames: Vec<_> = runs
        .iter()
        .map(|r| {
            let f = heapseg::frame::Frame::read_csv(
                ndir.join(format!("seed-{}", r.seed)).join("final.csv"),
            )
            .unwrap();
            (r.seed, r.run.clone(), f)
        })
        .collect();
    let nr = NewReference {
        case: "tiny-repose".into(),
        engine: Engine::Yade,
        engine_version: "test".into(),
        scene_hash: s.content_hash(),
        input_fingerprint: Engine::Yade.input_fingerprint(&s),
        command: "test".into(),
        date: "today".into(),
        failed: Vec::new(),
        notes: Vec::new(),
        imported: false,
    };
    assert!(nr.input_fingerprint.is_some());
    reference::write(&root, &nr, &s, &frames).unwrap();
    assert!(root.join("tiny-repose/yade/PROVENANCE").exists());
    assert!(root.join("tiny-repose/yade/seed-1.csv.gz").exists());
    let opts = VerifyOptions {
        engines: vec![Engine::Native, Engine::Yade],
        seeds: 2,
        live: false,
        reference_root: root.clone(),
        out: dir.path().join("out"),
        threads: None,
        jobs: 1,
        perturb: Vec::new(),
        live_budget_s: None,
    };
    let case = Case {
        label: "tiny-repose".into(),
        scene: s.clone(),
    };
    let o = verify::outcome(&case, Engine::Yade, &opts, &mut |_| {}).unwrap();
    assert_eq!(o.source, Source::Stored);
    assert_eq!(o.seeds, [1, 2]);
    // re-analysed per seed: the same heaps as the native runs that made the frames
    for (m, r) in o.runs.iter().zip(&runs) {
        assert_eq!(m.angle_deg, r.heap.angle_of_repose_deg);
        assert_eq!(m.packing_fraction, r.heap.packing_fraction);
    }
    let rows = verify::compare(
        "tiny-repose",
        &[
            verify::outcome(&case, Engine::Native, &opts, &mut |_| {}).unwrap(),
            o,
        ],
        &verify::Margins::default(),
    );
    // Stored = the same native numbers: every compared metric agrees exactly.
    for r in rows
        .iter()
        .filter(|r| r.engine == Engine::Yade && r.comparison.difference.is_finite())
    {
        assert_eq!(r.comparison.difference, 0.0, "{r:?}");
    }
    // A reference made from another generated script (the bridge changed since) is stale
    // as well: it is not used, and the note says why.
    let root_b = dir.path().join("reference-old-bridge");
    let old_bridge = NewReference {
        input_fingerprint: Some("0123456789abcdef".into()),
        ..nr.clone()
    };
    reference::write(&root_b, &old_bridge, &s, &frames).unwrap();
    let opts_b = VerifyOptions {
        engines: vec![Engine::Yade],
        seeds: 1,
        reference_root: root_b,
        live_budget_s: Some(1.0),
        ..opts.clone()
    };
    let ob = verify::outcome(&case, Engine::Yade, &opts_b, &mut |_| {}).unwrap();
    assert_ne!(ob.source, Source::Stored);
    assert!(
        ob.notes.iter().any(|n| n.contains("the bridge changed")),
        "{:?}",
        ob.notes
    );
    // What the provenance notes about a reference (a known flaw of the bridge it was
    // made with) reaches the verdict rows' notes.
    let root_n = dir.path().join("reference-noted");
    let noted = NewReference {
        notes: vec!["made with a script that braked spheres at the mirror".into()],
        ..nr.clone()
    };
    reference::write(&root_n, &noted, &s, &frames).unwrap();
    let opts_n = VerifyOptions {
        engines: vec![Engine::Yade],
        reference_root: root_n,
        ..opts.clone()
    };
    let on = verify::outcome(&case, Engine::Yade, &opts_n, &mut |_| {}).unwrap();
    assert_eq!(on.source, Source::Stored);
    assert!(
        on.notes
            .iter()
            .any(|n| n == "stored reference: made with a script that braked spheres at the mirror"),
        "{:?}",
        on.notes
    );
    // A changed scene makes the stored reference stale: it is not used.
    let changed = scene::load(
        SCENE,
        &scene::parse_overrides(&["run.seed=9".into()]).unwrap(),
    )
    .unwrap();
    let case2 = Case {
        label: "tiny-repose".into(),
        scene: changed,
    };
    // With a live budget far below the estimated YADE run, verify does not start it on
    // its own: the engine is unavailable, and the message says how to store a reference.
    let opts2 = VerifyOptions {
        engines: vec![Engine::Yade],
        seeds: 1,
        live_budget_s: Some(1.0),
        ..opts
    };
    let est = verify::live_cost_estimate_s(Engine::Yade, &case2.scene, 1).unwrap();
    assert!(est > 1.0, "{est}");
    let o2 = verify::outcome(&case2, Engine::Yade, &opts2, &mut |_| {}).unwrap();
    assert_ne!(o2.source, Source::Stored);
    if heapseg::engines::yade::available() {
        assert_eq!(o2.source, Source::Unavailable);
        let why = o2.error.unwrap_or_default();
        assert!(
            why.contains("reference regenerate tiny-repose --engines yade"),
            "{why}"
        );
    }
}

/// A scene LIGGGHTS 3.8 refuses (a restitution at or below 0.05) is a limit of that
/// code: verify says "not compared" and why, runs nothing for it and does not count it as
/// a failed run (which would make the exit code 1).
#[test]
fn a_scene_liggghts_refuses_is_not_compared_rather_than_failed() {
    use heapseg::analysis::equivalence::Verdict;
    use heapseg::verify::{self, Case, Source, VerifyOptions};
    let dir = tempfile::tempdir().unwrap();
    let s = scene::load(
        SCENE,
        &scene::parse_overrides(&["pairs.0.restitution=0.04".into()]).unwrap(),
    )
    .unwrap();
    let opts = VerifyOptions {
        engines: vec![Engine::Native, Engine::Liggghts],
        seeds: 2,
        live: true,
        reference_root: dir.path().join("reference"),
        out: dir.path().join("out"),
        threads: None,
        jobs: 1,
        perturb: Vec::new(),
        live_budget_s: None,
    };
    let case = Case {
        label: "tiny-repose".into(),
        scene: s,
    };
    let o = verify::outcome(&case, Engine::Liggghts, &opts, &mut |e| {
        panic!("nothing may run for a refused scene: {e:?}")
    })
    .unwrap();
    assert_eq!(o.source, Source::Unavailable);
    assert!(!o.failed, "a refusal is not a failed run");
    let why = o.error.clone().unwrap_or_default();
    assert!(
        why.contains("cannot run this scene") && why.contains("0.05"),
        "{why}"
    );
    let rows = verify::compare("tiny-repose", &[o], &verify::Margins::default());
    assert_eq!(rows.len(), 1);
    assert_eq!(rows[0].comparison.verdict, Verdict::NotCompared);
    assert!(rows[0].note.contains("restitution"), "{}", rows[0].note);
    // YADE runs restitutions that low: it is not refused.
    assert_eq!(Engine::Yade.refuses(&case.scene), None);
    assert_eq!(
        Engine::Liggghts.refuses(&scene::load(SCENE, &[]).unwrap()),
        None
    );
}

/// The same tiny heap on live YADE agrees with native (when written: native 32.57 ±
/// 2.14°, YADE 32.22 ± 2.02°, packing 0.372 vs 0.353, 3 seeds each).
#[test]
fn yade_agrees_on_the_tiny_heap() {
    if !engine_or_skip("yade") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    assert_live_agreement("yade", &dir.path().join("yade"), &["--threads", "1"]);
}
