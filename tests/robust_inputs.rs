//! Inputs that look valid but are not (issue 15): absurd scenes refused with their
//! estimated cost before anything runs, and output directories that cannot be written.

use assert_cmd::Command;
use predicates::prelude::*;

fn heapseg() -> Command {
    Command::cargo_bin("heapseg").unwrap()
}

/// `scene check` and `run` both refuse (exit 2) with the estimate named; `run` writes
/// nothing.
fn refused(sets: &[&str], wants: &[&str]) {
    let mut check = heapseg();
    check.args(["scene", "check", "segregation-slot-case2-ci"]);
    for s in sets {
        check.args(["--set", s]);
    }
    let mut a = check.assert().code(2);
    for w in wants {
        a = a.stderr(predicate::str::contains(*w));
    }
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let mut run = heapseg();
    run.args([
        "run",
        "segregation-slot-case2-ci",
        "--engine",
        "native",
        "--out",
    ])
    .arg(&out);
    for s in sets {
        run.args(["--set", s]);
    }
    let mut a = run
        .timeout(std::time::Duration::from_secs(60))
        .assert()
        .code(2);
    for w in wants {
        a = a.stderr(predicate::str::contains(*w));
    }
    assert!(!out.exists(), "a refused run wrote {}", out.display());
}

#[test]
fn duration_of_1e300_s_is_refused_with_its_cost() {
    refused(
        &["run.duration=1e300", "feed.stop=0.6"],
        &[
            "run.duration = 1e300 s",
            "particle-steps",
            "1.752e305 steps",
            "more than 1.8e308 particle-steps",
            "run.force_cost = true",
        ],
    );
}

#[test]
fn a_feed_of_5e11_particles_is_refused_with_its_count() {
    refused(
        &["feed.volume_rate=1000"],
        &[
            "particles (initial plus all the feed schedules)",
            "more than 5e7 particles",
        ],
    );
}

#[test]
fn force_cost_lets_an_absurd_scene_check() {
    heapseg()
        .args(["scene", "check", "segregation-slot-case2-ci"])
        .args([
            "--set",
            "run.duration=1e300",
            "--set",
            "run.force_cost=true",
        ])
        .assert()
        .success();
}

#[test]
fn every_preset_is_below_the_cost_limit() {
    // the full report-scale runs are expensive but not absurd: they must check
    for name in heapseg::scene::preset_names() {
        let s = heapseg::scene::load_any(name, &[]).unwrap_or_else(|e| panic!("{name}: {e}"));
        let c = heapseg::model::plan::cost_estimate(&s).unwrap();
        assert!(
            c.particle_steps < heapseg::model::plan::MAX_PARTICLE_STEPS / 5.0,
            "{name}: {c:?}"
        );
    }
}
