//! Polydisperse species (`size_spread`, `size_classes`; issue 14, experiment 4): a species
//! with spread s runs as K equal-width size classes d_k = d (1 − s + s (2k + 1)/K), fed in
//! equal numbers, stratified per block of K insertions.
//!
//! Closed forms pinned here:
//! - the classes' mean diameter is d, and their mean volume is
//!   π d³/6 · (1 + s² (1 − 1/K²)) (the variance of the midpoints of K equal bins of
//!   [−s, s] is s² (1 − 1/K²)/3, and E[(1 + u)³] = 1 + 3 E[u²] for a symmetric u);
//! - the feed's solid volume over the pour equals `volume_rate` × its duration, to within
//!   one particle (the number rate comes from the mean volume);
//! - the Rayleigh time, ∝ R, is set by the smallest class: (1 − s + s/K) of the
//!   monodisperse one;
//! - each class's mass is ρ π d_k³/6 and its pair entries are R* = R_i R_j/(R_i + R_j).
//!
//! LIGGGHTS runs a polydisperse species as one particle template per class (run for real
//! below); the YADE bridge refuses it by name.
//!
//! A monodisperse scene is untouched (same schedule, same pair table, same run, bit for
//! bit): the other tests and the cross-code snapshot pin that.

mod common;

use heapseg::engines::{Engine, RunOptions};
use heapseg::model::{feed, pairs::PairTable};
use heapseg::scene::{Scene, Species, load_any, load_str, parse_overrides};

const TINY: &str = "tests/data/tiny-repose.toml";

fn tiny(extra: &[&str]) -> Scene {
    let sets: Vec<String> = extra.iter().map(|s| s.to_string()).collect();
    load_any(TINY, &parse_overrides(&sets).unwrap()).unwrap()
}

fn poly(spread: f64, classes: usize) -> Scene {
    tiny(&[
        &format!("species.coarse.size_spread={spread}"),
        &format!("species.coarse.size_classes={classes}"),
    ])
}

/// A 0.15 s pour of the tiny heap's glass at ±10 % in 5 classes (~110 particles).
fn short_poly_pour() -> Scene {
    tiny(&[
        "species.coarse.size_spread=0.1",
        "species.coarse.size_classes=5",
        "feed.stop=0.15",
        "run.duration=0.2",
        "run.output_interval=0.2",
    ])
}

/// Particles of `frame` per size class of species 0 (a radius that is no class panics).
fn class_counts(frame: &heapseg::frame::Frame, d: &[f64], rel_tol: f64) -> Vec<usize> {
    let mut seen = vec![0usize; d.len()];
    for p in &frame.particles {
        let k = d
            .iter()
            .position(|&dk| (2.0 * p.radius / dk - 1.0).abs() < rel_tol)
            .unwrap_or_else(|| panic!("radius {} is no class of {d:?}", p.radius));
        seen[k] += 1;
    }
    seen
}

#[test]
fn class_diameters_and_mean_volume_match_the_closed_form() {
    for (s, k) in [(0.1, 5usize), (0.1, 7), (0.25, 2), (0.3, 64)] {
        let sp = Species {
            name: "a".into(),
            diameter: 0.002,
            material: "glass".into(),
            size_spread: Some(s),
            size_classes: Some(k),
        };
        let c = sp.class_diameters();
        assert_eq!(c.len(), k);
        let mean = c.iter().sum::<f64>() / k as f64;
        assert!((mean / 0.002 - 1.0).abs() < 1e-14, "mean diameter {mean}");
        assert!((c[0] / 0.002 - (1.0 - s + s / k as f64)).abs() < 1e-14);
        assert!((c[k - 1] / 0.002 - (1.0 + s - s / k as f64)).abs() < 1e-14);
        // equal widths
        for w in c.windows(2) {
            assert!(((w[1] - w[0]) / 0.002 - 2.0 * s / k as f64).abs() < 1e-14);
        }
        let v0 = std::f64::consts::PI * 0.002f64.powi(3) / 6.0;
        let want = v0 * (1.0 + s * s * (1.0 - 1.0 / (k * k) as f64));
        assert!(
            (sp.volume() / want - 1.0).abs() < 1e-13,
            "s = {s}, K = {k}: mean volume {} vs {want}",
            sp.volume()
        );
    }
    let mono = Species {
        name: "a".into(),
        diameter: 0.002,
        material: "glass".into(),
        size_spread: None,
        size_classes: None,
    };
    assert_eq!(mono.class_diameters(), vec![0.002]);
    assert_eq!(mono.volume(), std::f64::consts::PI * 0.002f64.powi(3) / 6.0);
}

#[test]
fn feed_is_stratified_over_classes_and_delivers_the_volume_rate() {
    let (s, k) = (0.1, 5usize);
    let scene = poly(s, k);
    let f = scene.feed.as_ref().unwrap();
    let plan = feed::plan(&scene).unwrap();
    assert_eq!(plan.dropped, 0);
    let sp = &scene.species[0];
    let d = sp.class_diameters();
    // Every block of K consecutive insertions (in schedule order, i.e. the regular
    // times; postponed ones are re-queued later) holds every class; compare the counts.
    let mut counts = vec![0usize; k];
    for ins in &plan.insertions {
        assert!(ins.class < k, "class {} of {k}", ins.class);
        counts[ins.class] += 1;
    }
    let (lo, hi) = (counts.iter().min().unwrap(), counts.iter().max().unwrap());
    assert!(hi - lo <= 1, "class counts {counts:?}: not stratified");
    // Not one fixed order: the shuffle makes the first blocks differ.
    let first: Vec<usize> = plan.insertions[..k].iter().map(|i| i.class).collect();
    let second: Vec<usize> = plan.insertions[k..2 * k].iter().map(|i| i.class).collect();
    let mut sorted = first.clone();
    sorted.sort();
    assert_eq!(sorted, (0..k).collect::<Vec<_>>(), "first block {first:?}");
    assert!(first != second || plan.insertions.len() < 2 * k);
    // Solid volume fed = volume_rate × duration, within one particle.
    let vol: f64 = plan
        .insertions
        .iter()
        .map(|i| std::f64::consts::PI * d[i.class].powi(3) / 6.0)
        .sum();
    let want = f.volume_rate.unwrap() * (f.stop_time(&scene.run) - f.start);
    let one = std::f64::consts::PI * d[k - 1].powi(3) / 6.0;
    println!(
        "fed {vol:e} m3 in {} particles, want {want:e} (one particle {one:e}); counts {counts:?}",
        plan.insertions.len()
    );
    assert!((vol - want).abs() <= one, "fed {vol:e} vs {want:e}");
    // Same seed, same schedule; another seed, other classes.
    assert_eq!(feed::plan(&scene).unwrap(), plan);
    let other = tiny(&[
        "species.coarse.size_spread=0.1",
        "species.coarse.size_classes=5",
        "run.seed=2",
    ]);
    let p2 = feed::plan(&other).unwrap();
    assert!(
        p2.insertions
            .iter()
            .zip(&plan.insertions)
            .any(|(a, b)| a.class != b.class)
    );
}

#[test]
fn smallest_class_sets_the_time_step_and_classes_get_their_own_pair_entries() {
    let mono = tiny(&[]);
    let (s, k) = (0.1, 5usize);
    let p = poly(s, k);
    let (t_mono, _) = mono.rayleigh_time().unwrap();
    let (t_poly, _) = p.rayleigh_time().unwrap();
    let ratio = t_poly / t_mono;
    assert!(
        (ratio - (1.0 - s + s / k as f64)).abs() < 1e-12,
        "Rayleigh time ratio {ratio}"
    );
    let table = PairTable::new(&p).unwrap();
    assert_eq!(table.n_species, k);
    let d = p.species[0].class_diameters();
    let rho = p.material("glass").unwrap().density;
    for i in 0..k {
        let m = rho * std::f64::consts::PI * d[i].powi(3) / 6.0;
        assert!((table.species_mass[i] / m - 1.0).abs() < 1e-14);
        for j in 0..k {
            let (ri, rj) = (0.5 * d[i], 0.5 * d[j]);
            let e = table.species(i, j);
            assert!((e.r_star / (ri * rj / (ri + rj)) - 1.0).abs() < 1e-14);
        }
        // at a wall R* = R_i
        assert!((table.wall(i, 0).r_star / (0.5 * d[i]) - 1.0).abs() < 1e-14);
    }
    // The monodisperse table is one class per species.
    assert_eq!(PairTable::new(&mono).unwrap().n_species, mono.species.len());
}

#[test]
fn native_pour_has_every_class_and_the_same_result_on_one_and_two_threads() {
    let scene = short_poly_pour();
    let dir = tempfile::tempdir().unwrap();
    let run = |threads: usize| {
        let mut o = RunOptions::new(dir.path().join(format!("t{threads}")));
        o.threads = Some(threads);
        Engine::Native.run(&scene, &o).unwrap()
    };
    let a = run(1);
    let b = run(2);
    let d = scene.species[0].class_diameters();
    let n = a.final_frame.particles.len();
    assert!(n >= 20, "{n} particles");
    assert!(
        a.final_frame.particles.iter().all(|p| p.species == 0),
        "frames carry the species, not the class"
    );
    let seen = class_counts(&a.final_frame, &d, 1e-12);
    println!("{n} particles, per class {seen:?}");
    assert!(seen.iter().all(|&c| c > 0), "classes fed: {seen:?}");
    assert_eq!(a.final_frame, b.final_frame, "1 vs 2 threads");
}

#[test]
fn bad_spreads_and_unsupported_engines_are_refused_by_name() {
    let sets = |v: &[&str]| {
        let s: Vec<String> = v.iter().map(|x| x.to_string()).collect();
        load_any(TINY, &parse_overrides(&s).unwrap())
            .err()
            .map(|e| e.to_string())
    };
    let e = sets(&["species.coarse.size_spread=0.6"]).expect("0.6 refused");
    assert!(
        e.contains("species[0].size_spread = 0.6") && e.contains("(0, 0.5)"),
        "{e}"
    );
    let e = sets(&["species.coarse.size_spread=-0.1"]).expect("negative refused");
    assert!(e.contains("size_spread = -0.1"), "{e}");
    let e = sets(&["species.coarse.size_classes=5"]).expect("classes alone refused");
    assert!(
        e.contains("species[0].size_classes = 5: only with size_spread"),
        "{e}"
    );
    let e = sets(&[
        "species.coarse.size_spread=0.1",
        "species.coarse.size_classes=1",
    ])
    .expect("one class refused");
    assert!(e.contains("size_classes = 1: must be 2–64"), "{e}");
    // an initial particle of a polydisperse species: which diameter? refused
    let text = std::fs::read_to_string(TINY).unwrap()
        + "\n[[particles]]\nspecies = \"coarse\"\nposition = [0.02, 0.005, 0.01]\n";
    let o = parse_overrides(&["species.coarse.size_spread=0.1".to_string()]).unwrap();
    let e = load_str(&text, "initial.toml", &o).unwrap_err().to_string();
    assert!(
        e.contains("particles[0].species = \"coarse\": a polydisperse species"),
        "{e}"
    );
    assert!(load_str(&text, "initial.toml", &[]).is_ok());
    let p = poly(0.1, 5);
    let why = Engine::Yade
        .refuses(&p)
        .expect("the YADE bridge refuses size_spread");
    assert!(
        why.contains("species[0] (\"coarse\").size_spread")
            && why.contains("native engine and LIGGGHTS only"),
        "{why}"
    );
    assert!(Engine::Liggghts.refuses(&p).is_none());
    assert!(Engine::Yade.refuses(&tiny(&[])).is_none());
}

/// The LIGGGHTS deck: one template per class, weights 1/K of the species' fraction;
/// a monodisperse deck keeps its single template.
#[test]
fn liggghts_deck_has_one_template_per_class() {
    use heapseg::engines::liggghts::deck;
    let p = poly(0.1, 5);
    let d = deck::generate(&p, &Default::default()).unwrap();
    let tpl: Vec<&str> = d
        .input
        .lines()
        .filter(|l| l.contains("particletemplate/sphere"))
        .collect();
    assert_eq!(tpl.len(), 5, "{tpl:?}");
    let diam = p.species[0].class_diameters();
    for (k, l) in tpl.iter().enumerate() {
        let r: f64 = l.rsplit(' ').next().unwrap().parse().unwrap();
        assert!((2.0 * r / diam[k] - 1.0).abs() < 1e-12, "{l}");
        assert!(l.starts_with(&format!("fix tpl_coarse_{k} ")), "{l}");
    }
    let dist = d
        .input
        .lines()
        .find(|l| l.contains("particledistribution/discrete/numberbased"))
        .unwrap();
    assert!(dist.ends_with(" 5 tpl_coarse_0 0.2 tpl_coarse_1 0.2 tpl_coarse_2 0.2 tpl_coarse_3 0.2 tpl_coarse_4 0.2"), "{dist}");
    // seeds distinct (LIGGGHTS wants a prime per template)
    let seeds: std::collections::BTreeSet<&str> =
        tpl.iter().map(|l| l.split(' ').nth(4).unwrap()).collect();
    assert_eq!(seeds.len(), 5, "{tpl:?}");
    let mono = deck::generate(&tiny(&[]), &Default::default()).unwrap();
    assert_eq!(
        mono.input
            .lines()
            .filter(|l| l.contains("particletemplate/sphere"))
            .count(),
        1
    );
}

/// LIGGGHTS 3.8 run for real on a short polydisperse pour: every particle has one of
/// the class radii and every class is there (LIGGGHTS draws templates at random by
/// weight: with ~110 particles and 5 classes, a class is missing with probability
/// below 1e-9).
#[test]
fn liggghts_pour_feeds_every_class() {
    if !common::require(
        heapseg::engines::liggghts::available(),
        "`liggghts` (apt-get install liggghts)",
        "liggghts_pour_feeds_every_class",
    ) {
        return;
    }
    let scene = short_poly_pour();
    let dir = tempfile::tempdir().unwrap();
    let mut o = RunOptions::new(dir.path());
    o.vtk = false;
    o.threads = Some(1);
    let r = Engine::Liggghts.run(&scene, &o).unwrap();
    let d = scene.species[0].class_diameters();
    // the dump holds the radius to %.17g (bit-exact natively; 1e-9 leaves room for
    // LIGGGHTS' own arithmetic on it)
    let seen = class_counts(&r.final_frame, &d, 1e-9);
    let n = r.final_frame.particles.len();
    println!("LIGGGHTS: {n} particles, per class {seen:?}");
    assert_eq!(n, feed::plan(&scene).unwrap().insertions.len());
    assert!(seen.iter().all(|&c| c > 0), "{seen:?}");
}

/// `scene check` names the size classes a polydisperse species runs as.
#[test]
fn scene_check_shows_the_size_classes() {
    let out = assert_cmd::Command::cargo_bin("heapseg")
        .unwrap()
        .args([
            "scene",
            "check",
            TINY,
            "--set",
            "species.coarse.size_spread=0.1",
        ])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    // d_k = 2 mm (0.9 + 0.1 (2k + 1)/7): 1.829 to 2.171 mm
    assert!(
        text.contains("1 species (7 size classes, 1.829–2.171 mm)"),
        "{text}"
    );
}
