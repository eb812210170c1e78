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

// ---------------------------------------------------------------------------------
// The SLM at the ends of every parameter's valid range: it solves, or the value is
// refused up front (exit 2) with the valid range; never a solver failure (exit 1).
// ---------------------------------------------------------------------------------

use heapseg::slm::params::{Dimension, Penetration, SlmParams};
use heapseg::slm::{presets, solve};

type Set = fn(&mut SlmParams, f64);

fn probes() -> Vec<(&'static str, Set, Vec<f64>)> {
    vec![
        (
            "mixing_ratio",
            |p, v| p.mixing_ratio = v,
            vec![1e-9, 1e-8, 0.999, 1.0 - 1e-9],
        ),
        (
            "feed_rate",
            |p, v| p.feed_rate = v,
            vec![1e-12, 1e-9, 1e-3, 1.0],
        ),
        (
            "layer_thickness",
            |p, v| p.layer_thickness = v,
            vec![1e-9, 1e-5, 0.29],
        ),
        ("heap_length", |p, v| p.heap_length = v, vec![0.031, 100.0]),
        ("width", |p, v| p.width = v, vec![1e-9, 1e-4, 100.0]),
        (
            "feeder_opening",
            |p, v| p.feeder_opening = v,
            vec![1e-9, 1e-4, 0.4],
        ),
        (
            "repose_angle",
            |p, v| p.repose_angle = v,
            vec![1e-6, 1.0, 89.0, 90.0 - 1e-6],
        ),
        (
            "penetration_rate",
            |p, v| p.penetration = Penetration::Given(v),
            vec![0.0, 1e-12, 1.0, 1e3],
        ),
        (
            "velocity_ratio",
            |p, v| p.velocity_ratio = v,
            vec![1e-9, 1e-3, 1.0],
        ),
        (
            "packing_rate",
            |p, v| p.packing_rate = v,
            vec![0.0, 1.0, 1e3],
        ),
        (
            "voidage_remained",
            |p, v| p.voidage_remained = v,
            vec![0.0, 0.999],
        ),
        (
            "voidage_segregating",
            |p, v| p.voidage_segregating = v,
            vec![0.0, 0.999],
        ),
        (
            "voidage_separated",
            |p, v| p.voidage_separated = v,
            vec![0.0, 0.999],
        ),
        (
            "voidage_packed",
            |p, v| p.voidage_packed = v,
            vec![0.0, 0.999],
        ),
        (
            "numerics.rtol",
            |p, v| p.numerics.rtol = v,
            vec![1e-12, 0.1],
        ),
        (
            "numerics.atol",
            |p, v| p.numerics.atol = v,
            vec![1e-15, 1e-6, 1e-5, 0.1],
        ),
        (
            "numerics.exhaustion_thickness",
            |p, v| p.numerics.exhaustion_thickness = v,
            vec![1e-9, 1e-5, 1e-4, 0.05],
        ),
    ]
}

#[test]
fn slm_solves_or_refuses_at_the_ends_of_every_range() {
    let mut failures = Vec::new();
    for d in [Dimension::Two, Dimension::Three] {
        for (key, set, values) in probes() {
            for v in values {
                let mut p = presets::table7(d);
                p.numerics.end_time = 0.5;
                p.numerics.output_times = vec![0.5];
                p.numerics.cells = 40;
                set(&mut p, v);
                let label = format!("{d:?} {key} = {v:e}");
                let p = match p.validated("probe") {
                    Ok(p) => p,
                    Err(e) => {
                        assert!(e.is_input(), "{label}: {e}");
                        // names a key (this one, or the one it combines with) and what is valid
                        assert!(
                            e.to_string().contains(" = ") && e.to_string().contains("must"),
                            "{label}: {e}"
                        );
                        continue;
                    }
                };
                match std::panic::catch_unwind(|| solve(&p)) {
                    Ok(Ok(s)) => {
                        let last = s.last();
                        let bad = format!("{last:?}").contains("NaN")
                            || format!("{last:?}").contains("inf");
                        if bad {
                            failures.push(format!("{label}: a NaN/inf in the solution"));
                        }
                    }
                    Ok(Err(e)) => failures.push(format!("{label}: exit {}: {e}", e.exit_code())),
                    Err(_) => failures.push(format!("{label}: panicked")),
                }
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
