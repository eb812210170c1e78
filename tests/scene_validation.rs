//! Scene validation: every bad scene is refused with a message that names the key
//! path, the value and what would be valid; unknown keys get the nearest valid key;
//! nothing panics. Each case starts from a small valid scene and breaks one thing.

use heapseg::error::Error;
use heapseg::scene::{self, load_str, parse_overrides};

const BASE: &str = r#"
name = "base"
dimension = 3

[domain]
min = [0.0, 0.0, 0.0]
max = [0.05, 0.01, 0.05]

[[materials]]
name = "glass"
density = 2500.0
youngs_modulus = 1e7
poisson_ratio = 0.25

[[materials]]
name = "steel"
density = 7900.0
youngs_modulus = 1e7
poisson_ratio = 0.28

[[pairs]]
materials = ["glass", "glass"]
restitution = 0.5
friction = 0.5
rolling_friction = 0.2
rolling_model = "cdt"

[[pairs]]
materials = ["glass", "steel"]
restitution = 0.5
friction = 0.5

[[species]]
name = "coarse"
diameter = 0.002
material = "glass"

[[species]]
name = "fine"
diameter = 0.000667
material = "glass"

[[walls]]
kind = "plane"
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
material = "steel"

[feed]
region = { min = [0.001, 0.001, 0.03], max = [0.009, 0.009, 0.034] }
coarse = "coarse"
fine = "fine"
mixing_ratio = 0.1
volume_rate = 3.17e-6

[run]
time_step_fraction = 0.2
duration = 1.0
output_interval = 0.1

[analysis]
heap_line = { origin = [0.0, 0.005, 0.0], direction = [1.0, 0.0, 0.0] }
"#;

/// Load BASE with `--set` overrides; return the error text.
fn err_set(sets: &[&str]) -> String {
    let ov = parse_overrides(&sets.iter().map(|s| s.to_string()).collect::<Vec<_>>())
        .expect("override syntax");
    match load_str(BASE, "bad.toml", &ov) {
        Ok(_) => panic!("scene with {sets:?} was accepted"),
        Err(e) => e.to_string(),
    }
}

/// Load BASE with a text replacement; return the error.
fn err_text(from: &str, to: &str) -> Error {
    assert!(BASE.contains(from), "BASE lacks {from:?}");
    let text = BASE.replacen(from, to, 1);
    match load_str(&text, "bad.toml", &[]) {
        Ok(_) => panic!("scene with {from:?} -> {to:?} was accepted"),
        Err(e) => e,
    }
}

fn has(msg: &str, parts: &[&str]) {
    for p in parts {
        assert!(msg.contains(p), "message lacks {p:?}:\n{msg}");
    }
}

#[test]
fn base_scene_is_valid() {
    let s = load_str(BASE, "base.toml", &[]).unwrap();
    assert_eq!(s.species.len(), 2);
}

#[test]
fn every_reference_scene_is_valid() {
    for (name, text) in scene::PRESETS {
        load_str(text, name, &[]).unwrap_or_else(|e| panic!("{name}: {e}"));
    }
}

#[test]
fn mixing_ratio_out_of_range() {
    has(
        &err_set(&["feed.mixing_ratio=1.2"]),
        &["bad.toml", "feed.mixing_ratio = 1.2: must be in (0, 1)"],
    );
    has(
        &err_set(&["feed.mixing_ratio=0"]),
        &["feed.mixing_ratio = 0: must be in (0, 1)"],
    );
}

#[test]
fn dimension_must_be_2_or_3() {
    has(
        &err_set(&["dimension=4"]),
        &["dimension = 4: must be 3", "or 2"],
    );
}

#[test]
fn time_step_above_rayleigh_names_both_numbers() {
    let s = load_str(BASE, "b", &[]).unwrap();
    let (tr, name) = s.rayleigh_time().unwrap();
    assert_eq!(name, "fine");
    let msg = err_set(&["run.time_step=1e-3"]);
    // both time_step and fraction given
    has(&msg, &["give either time_step", "not both"]);
    let text = BASE.replace("time_step_fraction = 0.2", "time_step = 1e-3");
    let msg = load_str(&text, "bad.toml", &[]).unwrap_err().to_string();
    has(
        &msg,
        &[
            "run.time_step = 1e-3 s",
            &format!("{tr:e}"),
            "\"fine\"",
            "force_time_step",
        ],
    );
    // forcing it is allowed
    let forced = text.replace("duration = 1.0", "duration = 1.0\nforce_time_step = true");
    assert!(load_str(&forced, "ok.toml", &[]).is_ok());
}

#[test]
fn time_step_fraction_above_one() {
    has(
        &err_set(&["run.time_step_fraction=1.5"]),
        &["run.time_step_fraction = 1.5", "must be in (0, 1]"],
    );
}

#[test]
fn no_time_step_at_all() {
    let e = err_text("time_step_fraction = 0.2\n", "");
    has(
        &e.to_string(),
        &["run: needs time_step (s) or time_step_fraction"],
    );
}

#[test]
fn unknown_key_suggests_nearest() {
    let e = err_text("mixing_ratio = 0.1", "mixing_ration = 0.1");
    let msg = e.to_string();
    has(
        &msg,
        &[
            "feed.mixing_ration",
            "unknown key",
            "did you mean `mixing_ratio`?",
        ],
    );
    // the key path names the key once (serde's path already ends with it)
    assert!(!msg.contains("mixing_ration.mixing_ration"), "{msg}");
    assert!(e.is_input());
}

#[test]
fn unknown_key_path_is_not_doubled() {
    let e = err_set(&["run.end_time=0.8"]);
    assert!(e.contains("run.end_time"), "{e}");
    assert!(!e.contains("end_time.end_time"), "{e}");
    assert!(e.contains(". Valid keys here: "), "{e}");
}

#[test]
fn unknown_top_level_key_suggests_nearest() {
    let e = err_text("dimension = 3", "dimension = 3\ngravty = [0.0, 0.0, -9.81]");
    has(&e.to_string(), &["gravty", "did you mean `gravity`?"]);
}

#[test]
fn unknown_key_in_a_wall_is_refused() {
    let e = err_text("normal = [0.0, 0.0, 1.0]", "normale = [0.0, 0.0, 1.0]");
    let msg = e.to_string();
    assert!(msg.contains("normale"), "{msg}");
}

#[test]
fn unknown_rolling_model_lists_valid_ones() {
    let e = err_text("rolling_model = \"cdt\"", "rolling_model = \"cdtt\"");
    has(
        &e.to_string(),
        &["\"cdtt\"", "did you mean \"cdt\"", "cdt-relative", "epsd"],
    );
}

#[test]
fn unknown_wall_kind() {
    let e = err_text("kind = \"plane\"", "kind = \"sphere\"");
    has(
        &e.to_string(),
        &["\"sphere\"", "plane", "rectangle", "cylinder", "cone"],
    );
}

#[test]
fn toml_syntax_error_names_line() {
    let e = err_text("duration = 1.0", "duration = = 1.0");
    match &e {
        Error::Parse { file, line, .. } => {
            assert_eq!(file, "bad.toml");
            let expect = BASE
                .lines()
                .position(|l| l.contains("duration = 1.0"))
                .unwrap()
                + 1;
            assert_eq!(*line, expect, "{e}");
        }
        other => panic!("expected a parse error, got {other}"),
    }
}

#[test]
fn missing_required_key() {
    let e = err_text("density = 2500.0\n", "");
    has(
        &e.to_string(),
        &["materials[0].density", "required key is missing"],
    );
}

#[test]
fn negative_density() {
    has(
        &err_set(&["materials.glass.density=-1"]),
        &["materials[0].density = -1: must be a positive number (kg/m³)"],
    );
}

#[test]
fn both_moduli_given() {
    has(
        &err_set(&["materials.glass.shear_modulus=4e6"]),
        &["materials[0]: give either youngs_modulus or shear_modulus, not both"],
    );
}

#[test]
fn no_modulus_given() {
    let e = err_text(
        "youngs_modulus = 1e7\npoisson_ratio = 0.25",
        "poisson_ratio = 0.25",
    );
    has(
        &e.to_string(),
        &[
            "materials[0]: needs youngs_modulus or shear_modulus",
            "Young's modulus",
        ],
    );
}

#[test]
fn poisson_ratio_out_of_range() {
    has(
        &err_set(&["materials.steel.poisson_ratio=0.6"]),
        &["materials[1].poisson_ratio = 0.6: must be in [0, 0.5)"],
    );
}

#[test]
fn restitution_out_of_range() {
    has(
        &err_set(&["pairs.glass/glass.restitution=1.5"]),
        &["pairs[0].restitution = 1.5: must be in (0, 1]"],
    );
    has(
        &err_set(&["pairs.glass/steel.restitution=0"]),
        &["pairs[1].restitution = 0: must be in (0, 1]"],
    );
}

#[test]
fn negative_friction() {
    has(
        &err_set(&["pairs.0.friction=-0.1"]),
        &["pairs[0].friction = -0.1: must be a number ≥ 0"],
    );
}

#[test]
fn rolling_friction_without_model_is_inconsistent() {
    has(
        &err_set(&["pairs.glass/glass.rolling_model=\"none\""]),
        &[
            "pairs[0].rolling_friction = 0.2",
            "rolling_model is \"none\"",
        ],
    );
}

#[test]
fn rolling_friction_above_one() {
    has(
        &err_set(&["pairs.0.rolling_friction=1.5"]),
        &["pairs[0].rolling_friction = 1.5: must be at most 1"],
    );
}

#[test]
fn pair_with_unknown_material() {
    has(
        &err_set(&["pairs.1.materials=[\"glass\", \"steal\"]"]),
        &["pairs[1].materials[1] = \"steal\": no such material; defined: glass, steel"],
    );
}

#[test]
fn missing_pair_for_touching_materials() {
    let e = err_text(
        "[[pairs]]\nmaterials = [\"glass\", \"steel\"]",
        "[[pairs]]\nmaterials = [\"steel\", \"steel\"]",
    );
    has(
        &e.to_string(),
        &[
            "no entry for materials [\"glass\", \"steel\"]",
            "add a [[pairs]]",
        ],
    );
}

#[test]
fn duplicate_pair() {
    let e = err_text(
        "materials = [\"glass\", \"steel\"]",
        "materials = [\"glass\", \"glass\"]",
    );
    has(
        &e.to_string(),
        &["pairs[1].materials = [\"glass\", \"glass\"]: this pair is already defined"],
    );
}

#[test]
fn duplicate_species_name() {
    has(
        &err_set(&["species.1.name=\"coarse\""]),
        &["species[1].name = \"coarse\": a species of this name is already defined"],
    );
}

#[test]
fn species_with_unknown_material() {
    has(
        &err_set(&["species.coarse.material=\"sand\""]),
        &["species[0].material = \"sand\": no such material"],
    );
}

#[test]
fn zero_diameter() {
    has(
        &err_set(&["species.fine.diameter=0"]),
        &["species[1].diameter = 0: must be a positive number (m)"],
    );
}

#[test]
fn domain_inverted() {
    has(
        &err_set(&["domain.max=[0.05, 0.01, -0.05]"]),
        &["domain.min[2] = 0 ≥ domain.max[2] = -0.05"],
    );
}

#[test]
fn zero_wall_normal() {
    has(
        &err_set(&["walls.0.normal=[0.0, 0.0, 0.0]"]),
        &["walls[0].normal = [0, 0, 0]: must be a non-zero vector"],
    );
}

#[test]
fn parallel_rectangle_edges() {
    let e = err_text(
        "kind = \"plane\"\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 0.0, 1.0]",
        "kind = \"rectangle\"\ncorner = [0.0, 0.0, 0.0]\nedge_a = [0.01, 0.0, 0.0]\nedge_b = [0.02, 0.0, 0.0]",
    );
    has(
        &e.to_string(),
        &["walls[0]: edge_a = [0.01, 0, 0] and edge_b = [0.02, 0, 0] are parallel"],
    );
}

#[test]
fn cone_with_equal_radii_is_a_cylinder() {
    let e = err_text(
        "kind = \"plane\"\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 0.0, 1.0]",
        "kind = \"cone\"\nbase = [0.0, 0.0, 0.0]\naxis = [0.0, 0.0, 0.05]\nradius_base = 0.01\nradius_top = 0.01",
    );
    has(
        &e.to_string(),
        &["radius_base = radius_top = 0.01", "use kind = \"cylinder\""],
    );
}

#[test]
fn negative_cylinder_radius() {
    let e = err_text(
        "kind = \"plane\"\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 0.0, 1.0]",
        "kind = \"cylinder\"\nbase = [0.0, 0.0, 0.0]\naxis = [0.0, 0.0, 0.05]\nradius = -0.01",
    );
    has(
        &e.to_string(),
        &["walls[0].radius = -0.01: must be a positive number (m)"],
    );
}

#[test]
fn feed_region_outside_domain() {
    has(
        &err_set(&["feed.region.max=[0.009, 0.009, 0.2]"]),
        &["feed.region = [0.001, 0.001, 0.03] – [0.009, 0.009, 0.2]: must lie inside the domain"],
    );
}

#[test]
fn feed_fine_larger_than_coarse() {
    has(
        &err_set(&["feed.coarse=\"fine\"", "feed.fine=\"coarse\""]),
        &[
            "feed.fine = \"coarse\" (diameter 0.002 m) is not smaller than feed.coarse = \"fine\"",
            "swap them",
        ],
    );
}

#[test]
fn feed_with_both_rates_and_volume_rate() {
    has(
        &err_set(&["feed.rates={ coarse = 750.0, fine = 202.0 }"]),
        &["feed: give either volume_rate", "not both"],
    );
}

#[test]
fn feed_without_any_rate() {
    let e = err_text("volume_rate = 3.17e-6\n", "");
    has(
        &e.to_string(),
        &["feed: needs volume_rate", "rates = { coarse"],
    );
}

#[test]
fn feed_stop_after_run_end() {
    has(
        &err_set(&["feed.stop=2.0"]),
        &["feed.stop = 2: after the end of the run (run.duration = 1)"],
    );
}

#[test]
fn feed_species_unknown() {
    has(
        &err_set(&["feed.fine=\"dust\""]),
        &["feed.fine = \"dust\": no such species; defined: coarse, fine"],
    );
}

#[test]
fn tank_clearances_inverted() {
    has(
        &err_set(&["feed.tank={ clearance_min = 6.0, clearance_max = 5.0 }"]),
        &["feed.tank: clearance_min = 6 > clearance_max = 5"],
    );
}

#[test]
fn output_interval_longer_than_run() {
    has(
        &err_set(&["run.output_interval=5.0"]),
        &["run.output_interval = 5: longer than run.duration = 1"],
    );
}

#[test]
fn negative_duration() {
    has(
        &err_set(&["run.duration=-1.0"]),
        &["run.duration = -1: must be a positive number (s)"],
    );
}

#[test]
fn planar_scene_needs_in_plane_gravity() {
    has(
        &err_set(&["dimension=2", "gravity=[0.0, -9.81, 0.0]"]),
        &["gravity = [0, -9.81, 0]: a planar scene moves in the x–z plane"],
    );
}

#[test]
fn plane_y_in_3d_scene() {
    has(
        &err_set(&["plane_y=0.005"]),
        &["plane_y = 0.005: only a planar scene"],
    );
}

#[test]
fn initial_particles_overlapping() {
    let text = format!(
        "{BASE}\n[[particles]]\nspecies = \"coarse\"\nposition = [0.02, 0.005, 0.01]\n\n[[particles]]\nspecies = \"coarse\"\nposition = [0.021, 0.005, 0.01]\n"
    );
    let msg = load_str(&text, "bad.toml", &[]).unwrap_err().to_string();
    has(
        &msg,
        &["particles[1].position = [0.021, 0.005, 0.01]: overlaps particles[0]"],
    );
}

#[test]
fn heap_line_not_horizontal() {
    has(
        &err_set(&["analysis.heap_line.direction=[1.0, 0.0, 1.0]"]),
        &["analysis.heap_line.direction = [1, 0, 1]: must be horizontal"],
    );
}

#[test]
fn too_few_boxes() {
    has(
        &err_set(&["analysis.boxes={ count = 1 }"]),
        &["analysis.boxes.count = 1: need at least 2 boxes"],
    );
}

#[test]
fn nan_is_refused() {
    has(
        &err_set(&["gravity=[0.0, 0.0, nan]"]),
        &["gravity = [0, 0, NaN]: every component must be a finite number"],
    );
}

#[test]
fn several_problems_are_all_reported() {
    let msg = err_set(&[
        "feed.mixing_ratio=1.2",
        "pairs.0.friction=-1",
        "dimension=5",
    ]);
    has(
        &msg,
        &[
            "3 problem(s)",
            "feed.mixing_ratio",
            "pairs[0].friction",
            "dimension = 5",
        ],
    );
}

#[test]
fn bad_override_paths_are_input_errors() {
    let ov = parse_overrides(&["pairs.7.friction=0.1".to_string()]).unwrap();
    let e = load_str(BASE, "b", &ov).unwrap_err();
    assert!(e.is_input());
    has(
        &e.to_string(),
        &["--set pairs.7.friction", "index 7 out of range"],
    );
    let ov = parse_overrides(&["materials.sand.density=1".to_string()]).unwrap();
    has(
        &load_str(BASE, "b", &ov).unwrap_err().to_string(),
        &["no item named `sand`"],
    );
    assert!(parse_overrides(&["novalue".to_string()]).is_err());
}

#[test]
fn overrides_change_the_scene() {
    let ov = parse_overrides(&[
        "pairs.glass/glass.rolling_friction=0.4".to_string(),
        "run.seed=7".to_string(),
        "name=renamed".to_string(),
    ])
    .unwrap();
    let s = load_str(BASE, "b", &ov).unwrap();
    assert_eq!(s.pair("glass", "glass").unwrap().rolling_friction, 0.4);
    assert_eq!(s.run.seed, 7);
    assert_eq!(s.name, "renamed");
}

#[test]
fn scene_round_trips_through_toml() {
    for (name, text) in scene::PRESETS {
        let s = load_str(text, name, &[]).unwrap();
        let again = load_str(&s.to_toml(), name, &[]).unwrap();
        assert_eq!(s, again, "{name}");
        assert_eq!(s.content_hash(), again.content_hash());
    }
}

#[test]
fn table2_moduli_read_as_youngs_give_textbook_shear_moduli() {
    let s = scene::load_any("repose-slot", &[]).unwrap();
    let glass = s.material("glass").unwrap();
    let steel = s.material("steel").unwrap();
    // G = E / (2 (1 + ν)): 28 GPa for glass, 78 GPa for steel.
    assert!((glass.shear() - 2.8e10).abs() < 1e6);
    assert!((steel.shear() - 2e11 / 2.56).abs() < 1e6);
}

#[test]
fn table1_number_rates_from_mixing_ratio_and_volume_rate() {
    // Eq. 91 with equal densities at 3.17 cm³/s, d_c = 2 mm, d_f = d_c/3.
    for (case, nf, nc) in [(1, 202.0, 750.0), (2, 2046.0, 682.0), (3, 6140.0, 531.0)] {
        let s = scene::load_any(&format!("segregation-slot-case{case}"), &[]).unwrap();
        let r = s.feed.as_ref().unwrap().number_rates(&s).unwrap();
        // The report's counts are rounded from d_f ≈ 0.67 mm; with φ_d = 3 exactly the
        // rates agree with Table 1 within 1.2 %.
        assert!(
            (r.fine - nf).abs() / nf < 0.012,
            "case {case}: fine {} vs {nf}",
            r.fine
        );
        assert!(
            (r.coarse - nc).abs() / nc < 0.012,
            "case {case}: coarse {} vs {nc}",
            r.coarse
        );
        // And they reproduce M_i exactly (Eq. 92).
        let phi: f64 = 3.0;
        let mi = 1.0 / (1.0 + r.coarse / r.fine * phi.powi(3));
        let want = s.feed.as_ref().unwrap().mixing_ratio.unwrap();
        assert!((mi - want).abs() < 1e-9, "case {case}: M_i {mi} vs {want}");
    }
}

#[test]
fn cdt_switches_are_checked() {
    // a bad value names the key and the valid ones
    has(
        &err_set(&["pairs.glass/glass.rolling_arm=\"rstar\""]),
        &[
            "rolling_arm",
            "\"rstar\"",
            "did you mean \"r-star\"",
            "contact",
        ],
    );
    has(
        &err_set(&["pairs.glass/glass.rolling_load=\"damped\""]),
        &["rolling_load", "\"damped\"", "total", "elastic"],
    );
    has(
        &err_set(&["pairs.glass/glass.rolling_omega=\"other\""]),
        &["rolling_omega", "\"other\"", "own", "relative"],
    );
    // only the CDT models read them
    has(
        &err_set(&[
            "pairs.glass/glass.rolling_model=\"epsd\"",
            "pairs.glass/glass.rolling_arm=\"r-star\"",
        ]),
        &[
            "pairs[0].rolling_arm = \"r-star\": only the CDT rolling models read it",
            "rolling_model is \"epsd\"",
        ],
    );
    has(
        &err_set(&[
            "pairs.glass/glass.rolling_model=\"cdt-explicit\"",
            "pairs.glass/glass.rolling_omega=\"relative\"",
        ]),
        &["pairs[0].rolling_omega = \"relative\"", "valid: \"own\""],
    );
    // epsd reads rolling_load (the load of its cap); a model that reads neither says so
    let none_load = err_set(&[
        "pairs.glass/glass.rolling_model=\"none\"",
        "pairs.glass/glass.rolling_friction=0.0",
        "pairs.glass/glass.rolling_load=\"elastic\"",
    ]);
    has(
        &none_load,
        &[
            "pairs[0].rolling_load = \"elastic\": only the CDT rolling models and epsd read it",
            "\"cdt-explicit\" or \"epsd\"",
        ],
    );
    // only epsd reads rolling_stiffness; on epsd both values are valid
    has(
        &err_set(&["pairs.glass/glass.rolling_stiffness=\"reference\""]),
        &[
            "pairs[0].rolling_stiffness = \"reference\": only the epsd rolling model reads it",
            "and rolling_model is \"cdt\"",
        ],
    );
    for v in ["overlap", "reference"] {
        let sets = parse_overrides(&[
            "pairs.glass/glass.rolling_model=\"epsd\"".to_string(),
            format!("pairs.glass/glass.rolling_stiffness=\"{v}\""),
        ])
        .unwrap();
        load_str(BASE, "ok.toml", &sets).unwrap();
    }
    // cdt-explicit and the limited own-ω cdt do not mix in one scene
    has(
        &err_set(&[
            "pairs.glass/glass.rolling_model=\"cdt-explicit\"",
            "pairs.glass/steel.rolling_friction=0.5",
            "pairs.glass/steel.rolling_model=\"cdt\"",
        ]),
        &[
            "pairs glass/glass: rolling_model = \"cdt-explicit\"",
            "pairs glass/steel",
        ],
    );
    // valid: every switch on each CDT model; unset switches leave the scene unchanged
    for model in ["cdt", "cdt-relative", "cdt-explicit"] {
        for (k, v) in [
            ("rolling_arm", "r-star"),
            ("rolling_arm", "contact"),
            ("rolling_load", "elastic"),
            ("rolling_load", "total"),
            ("rolling_omega", "own"),
            ("rolling_omega", "relative"),
        ] {
            if model == "cdt-explicit" && v == "relative" {
                continue;
            }
            let ov = parse_overrides(&[
                format!("pairs.glass/glass.rolling_model=\"{model}\""),
                format!("pairs.glass/glass.{k}=\"{v}\""),
            ])
            .unwrap();
            let s = load_str(BASE, "ok.toml", &ov).unwrap_or_else(|e| panic!("{model} {k}: {e}"));
            assert!(s.to_toml().contains(&format!("{k} = \"{v}\"")));
        }
    }
    let plain = load_str(BASE, "base.toml", &[]).unwrap();
    assert!(!plain.to_toml().contains("rolling_arm"));
    assert!(!plain.pairs[0].cdt_switched());
}
