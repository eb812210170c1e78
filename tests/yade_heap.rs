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

/// A feed place that stays taken: the particle waits at the feed region, is dropped
/// 0.5 s after its time (`dem::sim::RETRY_LIMIT`), and holds up no later particle — the
/// same on the native engine and in the YADE script. Without gravity a sphere of 2 mm
/// sits at rest at the bottom face of the feed region while 1 mm spheres are fed upward
/// at 0.2 m/s (all with the same velocity and none below the obstacle's centre, so no
/// fed sphere ever touches another or the obstacle once placed). Every scheduled place that overlaps the obstacle must be
/// dropped and every other one inserted. The script before 2026-12-21 stopped the feed
/// at the first blocked particle and, once it was dropped, placed the backlog along its
/// free-flight path: it dropped one particle instead of all that overlap.
#[test]
fn a_blocked_feed_place_waits_and_holds_up_no_one_on_both_engines() {
    if !common::require(yade::available(), "`yade`", "blocked_feed") {
        return;
    }
    let centre = [0.003, 0.003, 0.0025];
    let scene = common::SceneToml::new("blocked-feed", 3, [0.0; 3], [0.006, 0.006, 0.25])
        .gravity([0.0, 0.0, 0.0])
        .glass(1e6)
        .pair("glass", "glass", 0.5, 0.5, "")
        .species("small", 0.001, "glass")
        .species("big", 0.002, "glass")
        .raw(&format!(
            r#"
[[particles]]
species = "big"
position = {centre:?}
velocity = [0.0, 0.0, 0.0]
[feed]
region = {{ min = [0.0005, 0.0005, 0.0025], max = [0.0055, 0.0055, 0.0055] }}
coarse = "small"
rates = {{ coarse = 100.0 }}
velocity = [0.0, 0.0, 0.2]
stop = 0.4
[run]
time_step_fraction = 0.2
duration = 0.95
seed = 5
output_interval = 0.95
"#
        ))
        .load();
    let schedule = heapseg::model::feed::schedule(&scene).unwrap();
    let overlaps = |p: [f64; 3]| {
        let d2: f64 = (0..3).map(|c| (p[c] - centre[c]).powi(2)).sum();
        d2 < 0.0015f64.powi(2)
    };
    let blocked = schedule.iter().filter(|i| overlaps(i.position)).count();
    assert!(
        blocked >= 3 && blocked + 10 < schedule.len(),
        "{blocked} of {} scheduled places overlap the obstacle",
        schedule.len()
    );
    let dir = tempfile::tempdir().unwrap();
    let mut opts = RunOptions::new(dir.path().join("native"));
    opts.vtk = false;
    let native = heapseg::engines::native::run(&scene, &opts).unwrap();
    let mut opts = RunOptions::new(dir.path().join("yade"));
    opts.vtk = false;
    let yade = yade::run(&scene, &opts).unwrap_or_else(|e| panic!("{e}"));
    let feed = yade.metrics.extra.get("feed").cloned().unwrap_or_default();
    eprintln!(
        "blocked feed: {blocked} of {} places overlap; native {:?} dropped, yade feed {feed}",
        schedule.len(),
        native.metrics.extra.get("feed_dropped_at_insertion")
    );
    assert_eq!(
        native.metrics.extra.get("feed_dropped_at_insertion"),
        Some(&serde_json::Value::from(blocked as u64))
    );
    assert!(
        feed.to_string().contains(&format!("dropped={blocked} ")),
        "yade: {feed}"
    );
    for (name, r) in [("native", &native), ("yade", &yade)] {
        let f = &r.final_frame;
        assert_eq!(f.len(), 1 + schedule.len() - blocked, "{name}");
        // the obstacle was never touched
        let big = f.particles.iter().find(|p| p.radius == 0.001).unwrap();
        for (x, c) in big.position.iter().zip(centre) {
            assert!((x - c).abs() < 1e-12, "{name}: {big:?}");
        }
    }
    // the same particles on both engines, each where its free flight from its time put it
    let ids = |f: &heapseg::frame::Frame| {
        let mut v: Vec<(u64, f64)> = f
            .particles
            .iter()
            .filter(|p| p.radius < 0.001)
            .map(|p| (p.id, p.position[2]))
            .collect();
        v.sort_by_key(|a| a.0);
        v
    };
    let (a, b) = (ids(&native.final_frame), ids(&yade.final_frame));
    assert_eq!(
        a.iter().map(|x| x.0).collect::<Vec<_>>(),
        b.iter().map(|x| x.0).collect::<Vec<_>>()
    );
    for (x, y) in a.iter().zip(&b) {
        assert!(
            (x.1 - y.1).abs() < 1e-6,
            "particle {}: native z {} yade z {}",
            x.0,
            x.1,
            y.1
        );
    }
}
