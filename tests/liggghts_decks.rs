//! Deck generation: the committed decks in `liggghts-inputs/` (one folder per reference
//! scene: `in.heapseg` and `meshes/*.stl`) and `docs/liggghts-mapping.md` must be exactly
//! what the generator writes today (`HEAPSEG_BLESS=1` rewrites them; review the diff).
//! Plus: the deck holds only what a scene needs, the processor grid follows the geometry,
//! and scenes LIGGGHTS cannot express are refused with a message naming the key.

use heapseg::engines::liggghts::{self, DeckOptions, deck, docs};
use heapseg::error::Error;
use heapseg::scene::{self, Scene};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn bless() -> bool {
    std::env::var_os("HEAPSEG_BLESS").is_some()
}

fn load(name: &str, set: &[&str]) -> Scene {
    let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    let ov = scene::parse_overrides(&set).unwrap();
    scene::load_any(name, &ov).unwrap_or_else(|e| panic!("{e}"))
}

fn make_deck(sc: &Scene, ranks: usize) -> liggghts::Deck {
    liggghts::generate(sc, &DeckOptions { ranks }).unwrap_or_else(|e| panic!("{e}"))
}

fn files_under(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).into_iter().flatten().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push(p.strip_prefix(dir).unwrap().display().to_string());
            }
        }
    }
    out.sort();
    out
}

#[test]
fn committed_decks_match_the_generator() {
    let base = root().join("liggghts-inputs");
    let mut stale = Vec::new();
    for (name, _) in scene::PRESETS {
        let sc = load(name, &[]);
        let d = make_deck(&sc, 1);
        let dir = base.join(name);
        if bless() {
            if dir.exists() {
                std::fs::remove_dir_all(&dir).unwrap();
            }
            d.write_to(&dir).unwrap();
            continue;
        }
        let mut want: Vec<(String, String)> = vec![(deck::DECK_FILE.into(), d.input.clone())];
        want.extend(d.files.iter().cloned());
        let mut want_names: Vec<String> = want.iter().map(|(n, _)| n.clone()).collect();
        want_names.sort();
        let have = files_under(&dir);
        if have != want_names {
            stale.push(format!(
                "{name}: files {have:?}, generator writes {want_names:?}"
            ));
            continue;
        }
        for (rel, text) in &want {
            let got = std::fs::read_to_string(dir.join(rel)).unwrap_or_default();
            if &got != text {
                stale.push(format!("{name}/{rel} differs"));
            }
        }
    }
    assert!(
        stale.is_empty(),
        "liggghts-inputs/ is stale (regenerate with HEAPSEG_BLESS=1 cargo test --test liggghts_decks):\n  {}",
        stale.join("\n  ")
    );
}

#[test]
fn mapping_doc_matches_the_generator() {
    let path = root().join(docs::MAPPING_DOC);
    let text = docs::mapping_markdown().unwrap();
    if bless() {
        heapseg::output::write_atomic(&path, text.as_bytes()).unwrap();
        return;
    }
    let got = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        got == text,
        "{} is stale (regenerate with HEAPSEG_BLESS=1 cargo test --test liggghts_decks)",
        docs::MAPPING_DOC
    );
}

#[test]
fn export_cli_writes_the_committed_deck() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("deck");
    assert_cmd::Command::cargo_bin("heapseg")
        .unwrap()
        .args(["export", "liggghts", "conical-hopper-ci", "--out"])
        .arg(&out)
        .assert()
        .success()
        .stderr(predicates::str::contains("has no LIGGGHTS equivalent"));
    let committed = root().join("liggghts-inputs/conical-hopper-ci");
    for rel in ["in.heapseg", "meshes/hopper.stl"] {
        assert_eq!(
            std::fs::read_to_string(out.join(rel)).unwrap(),
            std::fs::read_to_string(committed.join(rel)).unwrap(),
            "{rel}"
        );
    }
    assert_cmd::Command::cargo_bin("heapseg")
        .unwrap()
        .args(["export", "no-such-code", "repose-slot-ci", "--out"])
        .arg(&out)
        .assert()
        .failure();
}

#[test]
fn only_what_the_scene_needs() {
    // soft CI materials: soft_particles? no (1e7 ≥ 5e6); hard? no
    let ci = make_deck(&load("repose-slot-ci", &[]), 1).input;
    assert!(!ci.contains("soft_particles") && !ci.contains("hard_particles"));
    assert!(ci.contains("rolling_friction cdt limitForce on"));
    assert!(ci.contains("coefficientRollingFriction"));
    assert!(
        !ci.contains("mesh/surface"),
        "all slot walls are primitives"
    );
    assert!(!ci.contains("\nprocessors "));
    assert!(!ci.contains("setforce"));
    assert!(ci.contains("check/timestep/gran"));
    assert!(ci.contains("format \"%d %d %.17g"));
    // Table 2 stiffness needs hard_particles
    let full = make_deck(&load("repose-slot", &[]), 1).input;
    assert!(full.contains("\nhard_particles yes\n"));
    assert!(!full.contains("soft_particles"));
    // μr = 0 everywhere: no rolling model, no rolling table
    let no_roll = make_deck(
        &load(
            "repose-slot-ci",
            &[
                "pairs.glass/glass.rolling_friction=0",
                "pairs.glass/steel.rolling_friction=0",
            ],
        ),
        1,
    );
    assert!(!no_roll.input.contains("rolling"), "{}", no_roll.input);
    assert!(no_roll.warnings.is_empty());
    // soft materials
    let soft = make_deck(
        &load("repose-slot-ci", &["materials.glass.youngs_modulus=1e6"]),
        1,
    );
    assert!(soft.input.contains("\nsoft_particles yes\n"));
    // no gravity line without gravity, no feed without feed
    let f = make_deck(&load("repose-slot-ci", &["gravity=[0.0, 0.0, 0.0]"]), 1).input;
    assert!(!f.contains("fix gravity"));
    assert!(
        f.contains("NOTE") && f.contains("tank needs gravity along −z") || !f.contains("tank_loop")
    );
    // the cone becomes one mesh, the outlet plate a primitive
    let cone = make_deck(&load("conical-hopper-ci", &[]), 1);
    assert_eq!(cone.files.len(), 1);
    assert!(
        cone.input
            .contains("fix mesh_hopper all mesh/surface file meshes/hopper.stl type 3")
    );
    assert!(
        cone.input
            .contains("primitive type 3 zplane 0 limitForce on")
    );
    assert!(
        cone.input
            .contains("particledistribution/discrete/numberbased")
    );
}

#[test]
fn cone_mesh_is_inside_the_domain_and_close_to_the_cone() {
    let sc = load("conical-hopper-ci", &[]);
    let d = make_deck(&sc, 1);
    let stl = &d.files[0].1;
    let rmin = 0.5 * 0.000666666666666667;
    let mut n = 0;
    for l in stl.lines().filter(|l| l.trim_start().starts_with("vertex")) {
        let v: Vec<f64> = l
            .split_whitespace()
            .skip(1)
            .map(|x| x.parse().unwrap())
            .collect();
        assert!(sc.domain.contains([v[0], v[1], v[2]]), "{v:?}");
        // exact cone radius at this height: 0.01 + (0.0388675 − 0.01) z / 0.05
        let r_exact = 0.01 + (0.0388675 - 0.01) * v[2] / 0.05;
        let r = (v[0] * v[0] + v[1] * v[1]).sqrt();
        assert!(
            r >= r_exact && r - r_exact <= 0.01 * rmin * 1.000001,
            "{r} vs {r_exact}"
        );
        n += 1;
    }
    assert!(n > 100);
}

#[test]
fn processor_grid_splits_across_the_slot() {
    let slot = load("segregation-slot-case1-ci", &[]);
    assert_eq!(deck::processor_grid(&slot, 1), [1, 1, 1]);
    assert_eq!(deck::processor_grid(&slot, 2), [1, 2, 1]);
    let cone = load("conical-hopper-ci", &[]);
    assert_eq!(deck::processor_grid(&cone, 2), [2, 1, 1]);
    assert_eq!(deck::processor_grid(&cone, 4), [2, 2, 1]);
    let d = make_deck(&slot, 2);
    assert!(d.input.contains("\nprocessors 1 2 1\n"));
    for np in 1..=12 {
        let g = deck::processor_grid(&cone, np);
        assert_eq!(g[0] * g[1] * g[2], np);
    }
}

#[test]
fn effective_restitution_passes_a_corrected_e() {
    let d = make_deck(
        &load(
            "repose-slot-ci",
            &["pairs.glass/glass.restitution_mode=effective"],
        ),
        1,
    );
    assert!(
        d.input
            .contains("restitution_mode = \"effective\": inputs corrected")
    );
    let line = d
        .input
        .lines()
        .skip_while(|l| !l.starts_with("fix m_restitution"))
        .nth(1)
        .unwrap();
    let e11: f64 = line.split_whitespace().next().unwrap().parse().unwrap();
    assert!(e11 < 0.5 && e11 > 0.4, "{e11}");
}

#[test]
fn the_feature_scene_maps_planar_meshes_and_initial_particles() {
    let sc = scene::load_str(docs::FEATURE_SCENE, "features", &[]).unwrap();
    let d = make_deck(&sc, 1);
    let t = &d.input;
    assert!(t.contains("fix planar all setforce NULL 0.0 NULL"));
    assert!(t.contains("rolling_friction epsd2"));
    assert!(t.contains("soft_particles yes"));
    assert!(t.contains("fix move_gate all move/mesh mesh mesh_gate linear 0 0 0.05"));
    assert!(t.contains("create_atoms 1 single 0.01 0.005 0.03 units box"));
    assert!(t.contains("omegay 2 omegaz 0"));
    assert!(t.contains("all_in no"));
    let names: Vec<&str> = d.files.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, ["meshes/ramp.stl", "meshes/gate.stl"]);
    // the drum spans the domain along y: a primitive
    assert!(t.contains("primitive type 2 ycylinder 0.024 0.025 0.025 limitForce on"));
}

fn input_err(sc: &Scene) -> String {
    match liggghts::generate(sc, &DeckOptions::default()) {
        Err(Error::Input(m)) => m,
        Err(e) => panic!("expected an input error, got {e}"),
        Ok(_) => panic!("expected an input error"),
    }
}

#[test]
fn scenes_liggghts_cannot_run_are_refused() {
    let mixed = load(
        "repose-slot-ci",
        &[
            "pairs.glass/glass.rolling_model=epsd",
            "pairs.glass/steel.rolling_model=cdt-relative",
        ],
    );
    assert_eq!(
        input_err(&mixed),
        "pairs glass/steel: rolling_model = cdt-relative, but another pair uses epsd; LIGGGHTS runs one rolling model for all pairs"
    );
    // planar: the slot's front/back plates are 5 mm from the plane and never touch
    let planar = make_deck(&load("repose-slot-ci", &["dimension=2"]), 1);
    assert!(planar.input.contains("setforce NULL 0.0 NULL"));
    // a tilted plane with a y component would push particles out of the plane
    let text = docs::FEATURE_SCENE.replace("normal = [0.2, 0.0, 1.0]", "normal = [0.2, 0.1, 1.0]");
    let sc = scene::load_str(&text, "tilted", &[]).unwrap();
    let m = input_err(&sc);
    assert!(
        m.starts_with("walls[0] (plane `ramp`): in a planar scene a wall must be mirror-symmetric about the plane y = 0.005"),
        "{m}"
    );
}

#[test]
fn restitution_liggghts_refuses_is_refused_up_front_naming_the_pair() {
    // LIGGGHTS 3.8 stops at startup on e <= 0.05; the generator says so first.
    let low = load("repose-slot-ci", &["pairs.glass/steel.restitution=0.05"]);
    let m = input_err(&low);
    assert!(
        m.contains("pairs glass/steel: restitution = 0.05")
            && m.contains("0.05 < coefficientRestitution <= 1 required")
            && !m.contains("glass/glass"),
        "{m}"
    );
    make_deck(
        &load("repose-slot-ci", &["pairs.glass/steel.restitution=0.06"]),
        1,
    );
    // The effective mode passes LIGGGHTS a smaller e than the scene's: the limit applies
    // to what LIGGGHTS is given, and the message says why.
    let eff = load(
        "repose-slot-ci",
        &[
            "pairs.glass/glass.restitution=0.06",
            "pairs.glass/glass.restitution_mode=effective",
        ],
    );
    let m = input_err(&eff);
    assert!(
        m.contains("pairs glass/glass: restitution = 0.06 (restitution_mode = \"effective\" gives LIGGGHTS e = "),
        "{m}"
    );
}

#[test]
fn cdt_variants_liggghts_cannot_run_are_refused() {
    for set in [
        &["pairs.glass/glass.rolling_arm=r-star"][..],
        &["pairs.glass/glass.rolling_load=elastic"][..],
        &["pairs.glass/glass.rolling_omega=relative"][..],
        &[
            "pairs.glass/glass.rolling_model=cdt-relative",
            "pairs.glass/steel.rolling_model=cdt-relative",
            "pairs.glass/glass.rolling_arm=contact",
        ][..],
        &[
            "pairs.glass/glass.rolling_model=cdt-explicit",
            "pairs.glass/steel.rolling_model=cdt-explicit",
        ][..],
        // YADE's fixed rolling stiffness: epsd2 takes k_r from the current k_t
        &[
            "pairs.glass/glass.rolling_model=epsd",
            "pairs.glass/steel.rolling_model=epsd",
            "pairs.glass/glass.rolling_stiffness=reference",
        ][..],
    ] {
        let m = input_err(&load("repose-slot-ci", set));
        assert!(
            m.starts_with("pairs glass/glass: ") && m.contains("has no LIGGGHTS equivalent"),
            "{set:?}: {m}"
        );
    }
    // the switches set to exactly LIGGGHTS's own choices: the plain cdt-relative deck
    let rel = [
        "pairs.glass/glass.rolling_model=cdt-relative",
        "pairs.glass/steel.rolling_model=cdt-relative",
    ];
    let plain = make_deck(&load("repose-slot-ci", &rel), 1);
    let mut all = rel.to_vec();
    all.extend([
        "pairs.glass/glass.rolling_arm=r-star",
        "pairs.glass/glass.rolling_load=elastic",
        "pairs.glass/glass.rolling_omega=relative",
    ]);
    let same = make_deck(&load("repose-slot-ci", &all), 1);
    // the same deck but for the scene's content hash (its text names the keys)
    let body = |t: &str| -> String {
        t.lines()
            .filter(|l| !l.starts_with("# scene content hash"))
            .collect::<Vec<_>>()
            .join("\n")
    };
    assert_ne!(plain.input, same.input);
    assert_eq!(body(&plain.input), body(&same.input));
    assert!(same.warnings.is_empty(), "{:?}", same.warnings);
}

/// A finished external run is reused only under the fingerprint of the input it was made
/// from: the same scene gives the same fingerprint, a seed or a friction that changes
/// the deck gives another, and native has none (its runs are keyed by the build).
#[test]
fn input_fingerprint_follows_the_generated_deck() {
    use heapseg::engines::Engine;
    let a = load("segregation-slot-case1-ci", &[]);
    let fa = Engine::Liggghts.input_fingerprint(&a).unwrap();
    assert_eq!(fa.len(), 16);
    assert_eq!(Engine::Liggghts.input_fingerprint(&a).unwrap(), fa);
    for set in ["run.seed=2", "pairs.0.friction=0.4"] {
        let b = load("segregation-slot-case1-ci", &[set]);
        assert_ne!(Engine::Liggghts.input_fingerprint(&b).unwrap(), fa, "{set}");
    }
    assert_eq!(Engine::Native.input_fingerprint(&a), None);
    let y = Engine::Yade.input_fingerprint(&a).unwrap();
    assert_ne!(y, fa);
    // a scene LIGGGHTS refuses has no deck, so nothing of it can be reused
    let low = load("segregation-slot-case1-ci", &["pairs.0.restitution=0.04"]);
    assert_eq!(Engine::Liggghts.input_fingerprint(&low), None);
}
