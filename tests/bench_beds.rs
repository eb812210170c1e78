//! The settled random beds of `heapseg bench dem` (`src/studies/beds.rs`): a poured tile
//! must be a physical random packing at rest — packing fraction between random loose and
//! random close packing (0.55–0.64 for frictional monodisperse spheres, away from the
//! walls), overlaps within what Hertz gives under the weight of the column, 99 % of the
//! spheres at rest — and tiles laid side by side must not overlap across a seam.

use assert_cmd::Command;
use heapseg::studies::beds::{Composition, D_COARSE, settled_tile, tiled_bed};
use predicates::prelude::*;

fn max_overlap(p: &[(u32, [f64; 3])]) -> f64 {
    let r = |s: u32| {
        if s == 0 {
            0.5 * D_COARSE
        } else {
            D_COARSE / 6.0
        }
    };
    let mut worst = 0.0f64;
    for (a, &(sa, xa)) in p.iter().enumerate() {
        for &(sb, xb) in &p[a + 1..] {
            let d: f64 = (0..3).map(|k| (xa[k] - xb[k]).powi(2)).sum::<f64>().sqrt();
            worst = worst.max((r(sa) + r(sb) - d) / r(sa).min(r(sb)));
        }
    }
    worst
}

#[test]
fn a_poured_tile_is_a_random_packing_at_rest_and_tiles_do_not_overlap() {
    let t = settled_tile(3, 600, Composition::Mono, 1).unwrap();
    assert_eq!(t.particles.len(), 600);
    assert!(t.v99 < 5e-3, "99 % of the spheres below {} m/s", t.v99);
    // Packing fraction in the bulk: centres more than 2 d from the floor, the top and
    // the side walls (spheres counted by their centres).
    let (lo, hi) = (2.0 * D_COARSE, t.height - 2.0 * D_COARSE);
    let margin = 2.0 * D_COARSE;
    let inside = t
        .particles
        .iter()
        .filter(|(_, x)| {
            x[2] > lo
                && x[2] < hi
                && (margin..t.width[0] - margin).contains(&x[0])
                && (margin..t.width[1] - margin).contains(&x[1])
        })
        .count();
    let v = inside as f64 * std::f64::consts::PI / 6.0 * D_COARSE.powi(3);
    let phi = v / ((t.width[0] - 2.0 * margin) * (t.width[1] - 2.0 * margin) * (hi - lo));
    assert!(
        (0.55..=0.64).contains(&phi),
        "bulk packing fraction {phi:.3} (tile {:.1} mm high)",
        1e3 * t.height
    );
    // Hertz: δ = (3 F / (4 E* √R*))^(2/3). The bottom layer carries the weight of the
    // column above it, height/d spheres of m g on average per sphere; the largest contact
    // force of a static packing stays within ~10× the mean (exponential tail).
    let (r, e_star) = (0.5 * D_COARSE, 1e7 / (2.0 * (1.0 - 0.25f64.powi(2))));
    let mass = 2500.0 * std::f64::consts::PI / 6.0 * D_COARSE.powi(3);
    let f_max = 10.0 * mass * 9.81 * t.height / D_COARSE;
    let bound = (3.0 * f_max / (4.0 * e_star * (0.5 * r).sqrt())).powf(2.0 / 3.0) / r;
    let ov = max_overlap(&t.particles);
    assert!(
        ov < bound,
        "largest overlap {:.2} % of the radius, Hertz bound {:.2} %",
        100.0 * ov,
        100.0 * bound
    );
    // Four tiles side by side: the count multiplies and no seam overlaps.
    let (scene, k) = tiled_bed(3, 2400, &t).unwrap();
    assert_eq!(k, 4);
    assert_eq!(scene.particles.len(), 2400);
    let all: Vec<(u32, [f64; 3])> = scene.particles.iter().map(|p| (0, p.position)).collect();
    assert!(max_overlap(&all) <= ov + 1e-12, "a seam overlaps");
    assert!((scene.domain.max[0] - 2.0 * t.width[0]).abs() < 1e-12);
}

#[test]
fn bench_dem_prints_a_row_per_bed_and_refuses_bad_sizes() {
    Command::cargo_bin("heapseg")
        .unwrap()
        .args([
            "bench", "dem", "--sizes", "300", "--dims", "2", "--mixes", "mono",
        ])
        .args(["--threads", "1", "--steps", "5", "--settle", "5"])
        .assert()
        .success()
        .stdout(predicate::str::is_match(r"random\s+mono\s+2\s+300\s+1\s+\d+×5").unwrap());
    Command::cargo_bin("heapseg")
        .unwrap()
        .args(["bench", "dem", "--sizes", "0"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("--sizes"));
}

/// `bench pour` states what else ran beside each run (on Linux: the cores other
/// processes kept busy and the host's steal share), in the table and in the CSV, so that
/// a speed figure carries its load.
#[test]
#[cfg(target_os = "linux")]
fn bench_pour_states_the_machine_load_of_each_run() {
    let dir = tempfile::tempdir().unwrap();
    Command::cargo_bin("heapseg")
        .unwrap()
        .args(["bench", "pour", "--engines", "native", "--threads", "1"])
        .args(["--reps", "1", "--duration", "0.01", "--out"])
        .arg(dir.path())
        .assert()
        .success()
        .stdout(predicate::str::contains("others  steal"))
        .stdout(
            predicate::str::is_match(
                r"native\s+1\s+\S+\s+\d+\s+\S+\s+\S+\s+\S+\s+\d+\s+\d+\s+\d+\.\d\d\s+\d+\.\d%",
            )
            .unwrap(),
        )
        .stdout(predicate::str::contains(
            "the machine besides this bench: other processes up to",
        ));
    let csv = std::fs::read_to_string(dir.path().join("bench-pour.csv")).unwrap();
    let mut lines = csv.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(&head[head.len() - 2..], ["other_cores", "steal_fraction"]);
    let row: Vec<&str> = lines.next().unwrap().split(',').collect();
    let others: f64 = row[head.len() - 2].parse().unwrap();
    let steal: f64 = row[head.len() - 1].parse().unwrap();
    assert!(others >= 0.0 && others.is_finite(), "{others}");
    assert!((0.0..=1.0).contains(&steal), "{steal}");
}
