//! Live YADE run of a small repose heap, read back into a Frame and analysed by heapseg.
//!
//! Physics: ~150 soft (E = 1e6 Pa) 2 mm glass spheres poured from heapseg's own feed
//! schedule into a 2.4 cm half slot (symmetry plane at x = 0, frictionless mirror; steel
//! floor, front, back and end) with μ = 0.5 and rolling resistance (the scene says `cdt`;
//! YADE runs the `epsd` moment law instead and warns). After the pour the heap must settle
//! (kinetic energy below 1e-7 J, mean speed below 5 mm/s), every fed particle must be there
//! (none lost, all inside the domain and above the floor), the particle ids and species
//! must be those of the schedule, and heapseg's heap analysis must find a heap that is
//! higher at the symmetry plane than at the end wall with a positive angle of repose.
//!
//! Skips (printing why) only when `yade` is absent and `CI` is unset.

mod common;
use common::mini_heap;
use heapseg::engines::RunOptions;
use heapseg::engines::yade;

#[test]
fn small_repose_heap_runs_settles_and_is_analysed() {
    if !common::require(yade::available(), "`yade`", "small_repose_heap") {
        return;
    }
    let scene = mini_heap();
    let schedule = heapseg::model::feed::schedule(&scene).unwrap();
    let dir = tempfile::Builder::new()
        .prefix("yade-heap-")
        .tempdir()
        .unwrap();
    let mut opts = RunOptions::new(dir.path());
    opts.vtk = false;
    // one OpenMP thread: on a loaded 2-core machine `-j 2` was 5x slower (spin-waiting)
    let t = std::time::Instant::now();
    let r = yade::run(&scene, &opts).unwrap_or_else(|e| panic!("{e}"));
    let wall = t.elapsed().as_secs_f64();
    heapseg::engines::write_outputs(dir.path(), &r).unwrap();
    let m = &r.metrics;
    eprintln!(
        "mini heap: {} particles, {} steps, {:.3} s simulated, {wall:.1} s wall, {:.3e} particle-steps/s, stop {}, {}",
        m.particles, m.steps, m.sim_time_s, m.particle_steps_per_s, m.stop_reason, m.engine_version
    );
    assert_eq!(m.engine, "yade");
    assert!(m.engine_version.starts_with("2023"), "{}", m.engine_version);

    // the frame as the analysis CLI reads it
    let f = yade::read_frame(dir.path().join("yade/post/final.txt")).unwrap();
    assert_eq!(f, r.final_frame);
    let csv = heapseg::frame::Frame::read_csv(dir.path().join("final.csv")).unwrap();
    assert_eq!(csv.len(), f.len());

    // every scheduled particle was inserted and none was lost
    assert!(schedule.len() >= 140, "{}", schedule.len());
    assert_eq!(f.len(), schedule.len(), "feed: {:?}", m.extra.get("feed"));
    let ids: Vec<u64> = f.particles.iter().map(|p| p.id).collect();
    assert_eq!(ids, (0..schedule.len() as u64).collect::<Vec<_>>());
    for p in &f.particles {
        assert_eq!(p.species, 0);
        assert_eq!(p.radius, 0.001);
        assert!(scene.domain.contains(p.position), "{p:?}");
        assert!(p.position[2] > 0.0009, "below the floor: {p:?}");
    }
    // settled by the scene's own criterion (total KE < 1e-7 J, which bounds any single
    // particle's speed by √(2e-7 J / m) ≈ 0.14 m/s); the bulk must be at rest
    let speeds: Vec<f64> = f
        .particles
        .iter()
        .map(|p| p.velocity.iter().map(|x| x * x).sum::<f64>().sqrt())
        .collect();
    let mean = speeds.iter().sum::<f64>() / speeds.len() as f64;
    let max = speeds.iter().copied().fold(0.0, f64::max);
    eprintln!("speeds: mean {mean:.2e} m/s, max {max:.2e} m/s");
    assert!(mean < 0.005, "mean speed {mean}");
    assert_eq!(m.stop_reason, "settled", "KE series {:?}", m.kinetic_energy);
    let dens = [2500.0];
    assert!(f.kinetic_energy(&dens) < 1e-7);

    // heapseg's analysis on the YADE frame
    let top = |x0: f64, x1: f64| {
        f.particles
            .iter()
            .filter(|p| p.position[0] >= x0 && p.position[0] < x1)
            .map(|p| p.position[2] + p.radius)
            .fold(0.0f64, f64::max)
    };
    let (h_sym, h_end) = (top(0.0, 0.004), top(0.020, 0.024));
    eprintln!("heap height at the symmetry plane {h_sym:.4} m, at the end wall {h_end:.4} m");
    assert!(h_sym > h_end + 0.002, "{h_sym} {h_end}");
    match heapseg::analysis::heap::analyze(&f, &scene) {
        Ok(h) => {
            eprintln!(
                "angle of repose {:.1} ± {:.1}°",
                h.angle_of_repose_deg, h.angle_stderr_deg
            );
            assert!(h.angle_of_repose_deg > 0.0 && h.angle_of_repose_deg < 60.0);
        }
        Err(e) => panic!("heap analysis of the YADE frame failed: {e}"),
    }
}
