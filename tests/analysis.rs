//! Heap analysis on synthetic heaps of known shape and composition.
//!
//! - Angle of repose: heaps packed below a line of known angle (20°, 30°, 40°), with a
//!   noisy surface, as a half heap against a wall and as a full heap with two flanks,
//!   must measure within 0.5° of the construction angle; the reported standard error
//!   must cover the truth at a few sigma.
//! - Particles in flight above the heap (the feed stream) must not move the surface.
//! - Sampling boxes: a heap whose fines sit only in the upper half gives M_j = 1 there
//!   and 0 below, and the segregation index of Eqs. 94–95 computed by hand; a uniform
//!   random mixture gives M_j ≈ M_i; packing fraction of a lattice bed matches its
//!   construction.
//! - Bulk packing fraction (the heap's `packing_fraction`): simple cubic lattices of
//!   known solid fraction, (π/6)(D/a)³ in 3D and (π/4)(D/a)² in a plane, measured within
//!   1 % at two spacings, whatever loose particles lie on the surface; a heap too low
//!   for the bulk region gives none.

use heapseg::analysis::heap::{HeapAxes, HeapSettings, analyze_with};
use heapseg::analysis::segregation::segregation_index;
use heapseg::frame::{Frame, Particle};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const D: f64 = 0.002;

fn settings(origin_x: f64) -> HeapSettings {
    HeapSettings {
        axes: HeapAxes::new([origin_x, 0.005, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -9.81]).unwrap(),
        top: None,
        toe: None,
        count: 10,
        width: 0.010,
        depth: 0.006,
        bin: D,
        rest_speed: (9.81 * D).sqrt(),
        fine: Some(1),
        density: vec![2500.0, 2500.0],
        planar: false,
    }
}

/// Spheres on a jittered staggered lattice in the slot 0 < y < 10 mm, kept where their
/// top is below `surface(x)`; x from x0 to x1. `fine(x, z)` picks the species.
fn heap(
    x0: f64,
    x1: f64,
    surface: impl Fn(f64) -> f64,
    fine: impl Fn(f64, f64, &mut ChaCha8Rng) -> bool,
    seed: u64,
) -> Frame {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut f = Frame::new(1.0);
    let dz = D * 0.87;
    let mut id = 0;
    let mut row = 0;
    let mut z = 0.5 * D;
    let zmax = (0..=1000)
        .map(|k| surface(x0 + (x1 - x0) * k as f64 / 1000.0))
        .fold(0.0, f64::max);
    while z < zmax {
        let off = if row % 2 == 0 { 0.0 } else { 0.5 * D };
        let mut x = x0 + 0.5 * D + off;
        while x < x1 {
            for &y in &[0.0015, 0.0035, 0.0055, 0.0075, 0.0095f64] {
                let y = y - off * 0.5;
                let jx = x + rng.random_range(-0.05..0.05) * D;
                let jz = z + rng.random_range(-0.05..0.05) * D;
                if jz + 0.5 * D <= surface(jx) && y > 0.0 {
                    let sp = if fine(jx, jz, &mut rng) { 1 } else { 0 };
                    f.particles.push(Particle {
                        id,
                        species: sp,
                        radius: 0.5 * D,
                        position: [jx, y, jz],
                        velocity: [0.0; 3],
                        omega: None,
                    });
                    id += 1;
                }
            }
            x += D;
        }
        z += dz;
        row += 1;
    }
    f
}

fn half_heap(angle_deg: f64, seed: u64) -> Frame {
    let t = angle_deg.to_radians().tan();
    let l = 0.20;
    heap(
        0.0,
        l + 0.02,
        |x| ((l - x) * t).max(0.0) + 0.004,
        |_, _, _| false,
        seed,
    )
}

#[test]
fn half_heaps_of_known_angle() {
    for (k, angle) in [20.0, 30.0, 40.0].into_iter().enumerate() {
        let f = half_heap(angle, k as u64);
        let m = analyze_with(&f, &settings(0.0), None).unwrap();
        println!(
            "{angle}°: measured {:.3} ± {:.3}° ({} points, top {:.4}, toe {:.4})",
            m.angle_of_repose_deg,
            m.angle_stderr_deg,
            m.flanks[0].points,
            m.flanks[0].top,
            m.flanks[0].toe
        );
        assert_eq!(m.flanks.len(), 1, "a half heap has one flank");
        assert!(
            (m.angle_of_repose_deg - angle).abs() < 0.5,
            "{angle}: {}",
            m.angle_of_repose_deg
        );
        assert!(m.angle_stderr_deg > 0.0 && m.angle_stderr_deg < 0.5);
    }
}

#[test]
fn noisy_surface() {
    // Surface roughness of ±1 diameter, random along the heap.
    let angle: f64 = 30.0;
    let t = angle.to_radians().tan();
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    let bumps: Vec<f64> = (0..400).map(|_| rng.random_range(-1.0..1.0) * D).collect();
    let surf = |x: f64| {
        let k = ((x / 0.001) as usize).min(399);
        ((0.2 - x) * t).max(0.0) + 0.006 + bumps[k]
    };
    let f = heap(0.0, 0.22, surf, |_, _, _| false, 7);
    let m = analyze_with(&f, &settings(0.0), None).unwrap();
    println!(
        "noisy 30°: {:.3} ± {:.3}°",
        m.angle_of_repose_deg, m.angle_stderr_deg
    );
    assert!(
        (m.angle_of_repose_deg - angle).abs() < 0.5,
        "{}",
        m.angle_of_repose_deg
    );
    // The error estimate must cover the truth within 3 sigma.
    assert!((m.angle_of_repose_deg - angle).abs() < 3.0 * m.angle_stderr_deg + 0.1);
}

#[test]
fn full_heap_has_two_flanks() {
    let angle: f64 = 35.0;
    let t = angle.to_radians().tan();
    let c = 0.2;
    let f = heap(
        0.0,
        0.4,
        |x| ((0.18 - (x - c).abs()) * t).max(0.0) + 0.004,
        |_, _, _| false,
        3,
    );
    let m = analyze_with(&f, &settings(c), None).unwrap();
    assert_eq!(m.flanks.len(), 2);
    for fl in &m.flanks {
        println!(
            "flank {}: {:.3} ± {:.3}°",
            fl.side, fl.angle_deg, fl.stderr_deg
        );
        assert!(
            (fl.angle_deg - angle).abs() < 0.5,
            "flank {}: {}",
            fl.side,
            fl.angle_deg
        );
    }
    assert!((m.angle_of_repose_deg - angle).abs() < 0.5);
    // Two flanks together are more certain than either.
    assert!(
        m.angle_stderr_deg
            <= m.flanks
                .iter()
                .map(|f| f.stderr_deg)
                .fold(f64::INFINITY, f64::min)
    );
}

#[test]
fn particles_in_flight_do_not_move_the_surface() {
    let mut f = half_heap(30.0, 11);
    let clean = analyze_with(&f, &settings(0.0), None).unwrap();
    // A feed stream: fast particles high above the top and along the flank.
    for k in 0..200u64 {
        let x = 0.002 + 0.0005 * (k % 40) as f64;
        f.particles.push(Particle {
            id: 10_000 + k,
            species: 0,
            radius: 0.5 * D,
            position: [x, 0.005, 0.2 + 0.002 * (k / 40) as f64],
            velocity: [0.0, 0.0, -1.0],
            omega: None,
        });
    }
    let m = analyze_with(&f, &settings(0.0), None).unwrap();
    assert_eq!(m.angle_of_repose_deg, clean.angle_of_repose_deg);
    assert_eq!(m.flanks[0].top, clean.flanks[0].top);
}

#[test]
fn fines_in_the_upper_half_give_a_step_profile_and_the_hand_computed_index() {
    let angle: f64 = 30.0;
    let t = angle.to_radians().tan();
    let l = 0.2;
    let f = heap(
        0.0,
        l + 0.02,
        |x| ((l - x) * t).max(0.0) + 0.004,
        |x, _, _| x < 0.5 * l,
        5,
    );
    let set = HeapSettings {
        top: Some(0.0),
        toe: Some(l),
        ..settings(0.0)
    };
    let m = analyze_with(&f, &set, Some(0.5)).unwrap();
    let prof: Vec<f64> = m.fine_fraction_profile.iter().map(|v| v.unwrap()).collect();
    println!("{prof:?}");
    // Boxes of 2 cm: the first five are all fine, the last five all coarse.
    for (j, v) in prof.iter().enumerate() {
        let want = if j < 5 { 1.0 } else { 0.0 };
        assert_eq!(*v, want, "box {j}");
    }
    // Eqs. 94–95 by hand: all |M_j − M_i| = 0.5, σ = √(10·0.25/9), I_s = σ/0.5.
    let want = (10.0 * 0.25 / 9.0f64).sqrt() / 0.5;
    assert!((m.segregation_index.unwrap() - want).abs() < 1e-12);
    assert_eq!(
        segregation_index(&prof, 0.5).unwrap(),
        m.segregation_index.unwrap()
    );
}

#[test]
fn uniform_mixture_gives_the_feed_ratio_in_every_box() {
    let t = 30f64.to_radians().tan();
    let l = 0.2;
    // Equal sizes, so the volume fraction is the number fraction: 30 % fines.
    let f = heap(
        0.0,
        l + 0.02,
        |x| ((l - x) * t).max(0.0) + 0.004,
        |_, _, r| r.random_bool(0.3),
        8,
    );
    let m = analyze_with(&f, &settings(0.0), Some(0.3)).unwrap();
    for (j, b) in m.boxes.iter().enumerate() {
        let v = b.fine_fraction.unwrap();
        // Binomial noise: σ = √(0.21/n).
        let sigma = (0.21 / b.particles as f64).sqrt();
        assert!(
            (v - 0.3).abs() < 4.0 * sigma,
            "box {j}: {v} with {} particles",
            b.particles
        );
    }
    assert!(
        m.segregation_index.unwrap() < 0.3,
        "{:?}",
        m.segregation_index
    );
}

#[test]
fn packing_fraction_of_a_lattice_bed() {
    // The lattice: 5 spheres per 10 mm across, rows 0.87 D apart, D apart along x:
    // solid fraction = (π D³/6 · 5) / (D · 0.010 · 0.87 D) ≈ 0.602 inside the bed.
    let t = 20f64.to_radians().tan();
    let l = 0.2;
    let f = heap(
        0.0,
        l + 0.02,
        |x| ((l - x) * t).max(0.0) + 0.004,
        |_, _, _| false,
        4,
    );
    let set = HeapSettings {
        fine: None,
        ..settings(0.0)
    };
    let m = analyze_with(&f, &set, None).unwrap();
    let lattice = (std::f64::consts::PI * D.powi(3) / 6.0 * 5.0) / (D * 0.010 * 0.87 * D);
    println!(
        "surface boxes {:.4} vs lattice {lattice:.4}",
        m.surface_packing_fraction
    );
    // The 6 mm box starts at the surface, whose top layer is partly empty: within 15 %.
    assert!((m.surface_packing_fraction - lattice).abs() / lattice < 0.15);
    assert!(m.segregation_index.is_none());
}

#[test]
fn empty_frame_and_tiny_heaps_are_errors_not_panics() {
    let set = settings(0.0);
    assert!(analyze_with(&Frame::new(0.0), &set, None).is_err());
    let mut f = Frame::new(0.0);
    f.particles.push(Particle {
        id: 0,
        species: 0,
        radius: 0.001,
        position: [0.01, 0.005, 0.001],
        velocity: [0.0; 3],
        omega: None,
    });
    let e = analyze_with(&f, &set, None).unwrap_err().to_string();
    assert!(e.contains("too small"), "{e}");
}

/// A simple cubic lattice of spacing `a` (spheres of diameter D; planar: discs in the
/// plane y = 5 mm) under the line z = (l − x) tan θ, x from 0 to l + 20 mm, the first
/// layer on the floor z = 0, across the 10 mm slot in whole cells, centred (3D), plus `loose`
/// spheres scattered on the surface.
fn cubic_heap(a: f64, planar: bool, loose: usize) -> Frame {
    let (t, l) = (30f64.to_radians().tan(), 0.2);
    let surface = |x: f64| ((l - x) * t).max(0.0) + 0.004;
    let mut f = Frame::new(1.0);
    let mut id = 0;
    let ys: Vec<f64> = if planar {
        vec![0.005]
    } else {
        let n = (0.010 / a).floor() as usize;
        let pad = 0.5 * (0.010 - n as f64 * a);
        (0..n).map(|k| pad + (k as f64 + 0.5) * a).collect()
    };
    let mut push = |x: f64, y: f64, z: f64| {
        f.particles.push(Particle {
            id,
            species: 0,
            radius: 0.5 * D,
            position: [x, y, z],
            velocity: [0.0; 3],
            omega: None,
        });
        id += 1;
    };
    let mut z = 0.5 * D;
    while z < surface(0.0) {
        let mut x = 0.5 * a;
        while x < l + 0.02 {
            if z + 0.5 * D <= surface(x) {
                for &y in &ys {
                    push(x, y, z);
                }
            }
            x += a;
        }
        z += a;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for _ in 0..loose {
        let x = rng.random_range(0.0..l);
        push(x, ys[0], surface(x) + 0.5 * D + rng.random_range(0.0..D));
    }
    f
}

#[test]
fn bulk_packing_of_cubic_lattices_in_3d_and_in_a_plane() {
    for planar in [false, true] {
        for a in [D, 1.15 * D] {
            let set = HeapSettings {
                fine: None,
                planar,
                ..settings(0.0)
            };
            // in 3D the slice is 10 mm wide and holds whole cells of n·a ≤ 10 mm
            let cells = (0.010 / a).floor() * a / 0.010;
            let want = if planar {
                std::f64::consts::PI / 4.0 * (D / a).powi(2)
            } else {
                std::f64::consts::PI / 6.0 * (D / a).powi(3) * cells
            };
            let clean = analyze_with(&cubic_heap(a, planar, 0), &set, None).unwrap();
            let got = clean.packing_fraction.unwrap();
            println!(
                "planar {planar}, a = {:.2} D: bulk {got:.4} vs lattice {want:.4}; surface boxes {:.4}",
                a / D,
                clean.surface_packing_fraction
            );
            assert!((got - want).abs() / want < 0.01, "{got} vs {want}");
            // Loose grains on the surface change the boxes, not the bulk.
            let rough = analyze_with(&cubic_heap(a, planar, 60), &set, None).unwrap();
            let bulk = rough.packing_fraction.unwrap();
            assert!((bulk - want).abs() / want < 0.01, "{bulk} vs {want}");
            assert!(
                (rough.surface_packing_fraction - clean.surface_packing_fraction).abs() > 1e-3,
                "the boxes did not see the loose grains"
            );
        }
    }
}

#[test]
fn a_heap_too_low_for_the_bulk_region_has_no_packing_fraction() {
    // About three diameters high: the angle is measured, but the bulk region (one
    // diameter above the floor to one below the surface) is nowhere two diameters tall.
    let t = 5f64.to_radians().tan();
    let f = heap(
        0.0,
        0.06,
        |x| ((0.05 - x) * t).max(0.0) + 0.002,
        |_, _, _| false,
        1,
    );
    let set = HeapSettings {
        fine: None,
        ..settings(0.0)
    };
    let m = analyze_with(&f, &set, None).unwrap();
    assert!(m.angle_of_repose_deg.is_finite());
    assert_eq!(m.packing_fraction, None, "{:?}", m.packing_fraction);
}
