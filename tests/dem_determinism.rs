//! Determinism: the same scene and seed give bit-identical results with 1 and 2 threads.
//!
//! Physics/engineering: pair forces are computed once per Verlet-list entry into their own
//! slot and gathered per particle in a fixed order (no racy scatter), the list is built in
//! fixed chunks, reductions are order-independent (max) or sequential (energies). So a
//! 2000-particle pour (binary feed into a box, with friction and CDT rolling resistance)
//! must end in exactly the same state — every bit of every position, velocity and ω — and
//! the same kinetic-energy history, whatever the thread count.

mod common;
use common::binary_pour;
use heapseg::engines::RunOptions;
use heapseg::scene::Scene;

/// A binary pour into the open glass box of the shared fixture.
fn pour() -> Scene {
    binary_pour(0.2, 0.26, 0.13).load()
}

#[test]
fn one_and_two_threads_are_bit_identical() {
    let scene = pour();
    let dir = tempfile::tempdir().unwrap();
    let run = |threads: usize| {
        let mut o = RunOptions::new(dir.path().join(format!("t{threads}")));
        o.threads = Some(threads);
        o.vtk = false;
        heapseg::engines::native::run(&scene, &o).unwrap()
    };
    let a = run(1);
    let b = run(2);
    assert_eq!(
        a.final_frame.len(),
        2000,
        "all 2000 fed particles are in the box"
    );
    assert_eq!(a.final_frame.len(), b.final_frame.len());
    let bits = |x: f64| x.to_bits();
    for (p, q) in a.final_frame.particles.iter().zip(&b.final_frame.particles) {
        assert_eq!(p.id, q.id);
        for k in 0..3 {
            assert_eq!(
                bits(p.position[k]),
                bits(q.position[k]),
                "particle {} x",
                p.id
            );
            assert_eq!(
                bits(p.velocity[k]),
                bits(q.velocity[k]),
                "particle {} v",
                p.id
            );
            assert_eq!(
                bits(p.omega.unwrap()[k]),
                bits(q.omega.unwrap()[k]),
                "particle {} ω",
                p.id
            );
        }
    }
    assert_eq!(a.metrics.kinetic_energy, b.metrics.kinetic_energy);
    assert_eq!(a.metrics.steps, b.metrics.steps);
    // The pour actually moved: something is still settling or resting on the floor.
    let zmax = a
        .final_frame
        .particles
        .iter()
        .map(|p| p.position[2])
        .fold(0.0, f64::max);
    assert!(zmax < 0.035, "pile top {zmax}");
    println!(
        "{} particles, {} steps, {:.3e} particle-steps/s (1 thread), {:.3e} (2 threads)",
        a.metrics.particles,
        a.metrics.steps,
        a.metrics.particle_steps_per_s,
        b.metrics.particle_steps_per_s
    );
}

/// A step that runs the next step's kick–drift in its closing pass (`Sim::step_then`, as
/// `run_steps`, `run_until` and the engine's loop do between outputs) must give the same
/// bits as steps run one by one: the fused pass calls the same per-particle arithmetic.
/// Checked on 2 threads (the fused pass's displacement maximum is reduced across chunks,
/// and decides the rebuilds), through the pour's insertions and rebuilds.
#[test]
fn fused_steps_are_bit_identical_to_single_steps() {
    use heapseg::dem::sim::Sim;
    use heapseg::math::D3;
    let scene = binary_pour(0.2, 0.26, 0.13).load();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    pool.install(|| {
        let mut single = Sim::<D3>::new(&scene).unwrap();
        let mut fused = Sim::<D3>::new(&scene).unwrap();
        let mut until = Sim::<D3>::new(&scene).unwrap();
        let n = 6000u64;
        for _ in 0..n {
            single.step().unwrap();
        }
        fused.run_steps(n).unwrap();
        until.run_until(single.time()).unwrap();
        assert!(single.len() > 500, "{} particles", single.len());
        assert!(single.rebuilds() > 20, "{} rebuilds", single.rebuilds());
        for other in [&fused, &until] {
            assert_eq!(other.steps(), single.steps());
            assert_eq!(other.rebuilds(), single.rebuilds());
            let (a, b) = (single.frame(), other.frame());
            assert_eq!(a.len(), b.len());
            for (p, q) in a.particles.iter().zip(&b.particles) {
                assert_eq!(p.id, q.id);
                for k in 0..3 {
                    assert_eq!(
                        p.position[k].to_bits(),
                        q.position[k].to_bits(),
                        "x of {}",
                        p.id
                    );
                    assert_eq!(
                        p.velocity[k].to_bits(),
                        q.velocity[k].to_bits(),
                        "v of {}",
                        p.id
                    );
                    assert_eq!(
                        p.omega.unwrap()[k].to_bits(),
                        q.omega.unwrap()[k].to_bits(),
                        "ω of {}",
                        p.id
                    );
                }
            }
        }
    });
}
