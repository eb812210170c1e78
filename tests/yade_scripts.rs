//! Golden tests of the YADE bridge that need no YADE: the committed scripts of every
//! reference scene (`yade-scripts/`) and the mapping table (`docs/yade-mapping.md`) are
//! regenerated and compared byte for byte; the frame parser reads a golden file exactly
//! and turns every kind of malformed input into a parse error with the right line.
//!
//! Regenerate after an intended change with `HEAPSEG_BLESS=1 cargo test --test yade_scripts`.
//!
//! The feed schedules of the full-scale scenes (up to 67 000 insertions, 13 MB in all) are
//! not committed; their SHA-256 is (`feed.txt.sha256`), and `heapseg export yade SCENE
//! --out yade-scripts/SCENE` writes the identical file.

use heapseg::engines::yade::{self, ScriptOptions, parse_frame, script};
use heapseg::error::Error;
use heapseg::scene::{PRESETS, load_any};
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn bless() -> bool {
    std::env::var_os("HEAPSEG_BLESS").is_some()
}

fn check_file(path: &Path, want: &str, failures: &mut Vec<String>) {
    if bless() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(path, want).unwrap();
        return;
    }
    match std::fs::read_to_string(path) {
        Ok(have) if have == want => {}
        Ok(_) => failures.push(format!(
            "{} differs from the generated text",
            path.display()
        )),
        Err(e) => failures.push(format!("{}: {e}", path.display())),
    }
}

fn sha(text: &str) -> String {
    Sha256::digest(text.as_bytes())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

#[test]
fn committed_scripts_match_the_generator() {
    let mut failures = Vec::new();
    for (name, _) in PRESETS {
        let scene = load_any(name, &[]).unwrap();
        let s = yade::generate(&scene, &ScriptOptions::default()).unwrap();
        let dir = root().join("yade-scripts").join(name);
        check_file(&dir.join(script::SCRIPT_FILE), &s.text, &mut failures);
        for (rel, text) in &s.files {
            if name.ends_with("-ci") {
                check_file(&dir.join(rel), text, &mut failures);
            } else {
                check_file(
                    &dir.join(format!("{rel}.sha256")),
                    &format!("{}  {rel}\n", sha(text)),
                    &mut failures,
                );
            }
        }
        // the script reads exactly the schedule the native engine uses
        let sched = heapseg::model::feed::schedule(&scene).unwrap();
        assert_eq!(s.feed_count, sched.len(), "{name}");
        if let Some((_, feed)) = s.files.iter().find(|(r, _)| r == script::FEED_FILE) {
            let rows: Vec<&str> = feed.lines().filter(|l| !l.starts_with('#')).collect();
            assert_eq!(rows.len(), sched.len(), "{name}");
            for (row, ins) in rows.iter().zip(&sched) {
                let f: Vec<f64> = row.split(' ').map(|x| x.parse().unwrap()).collect();
                assert_eq!(f[0], ins.time);
                assert_eq!(f[1] as usize, ins.species);
                assert_eq!([f[2], f[3], f[4]], ins.position);
                assert_eq!([f[5], f[6], f[7]], ins.velocity);
            }
        }
    }
    let doc = yade::doc::mapping_doc().unwrap();
    check_file(&root().join("docs/yade-mapping.md"), &doc, &mut failures);
    assert!(
        failures.is_empty(),
        "stale generated files (regenerate with HEAPSEG_BLESS=1 cargo test --test yade_scripts):\n{}",
        failures.join("\n")
    );
}

#[test]
fn script_holds_only_what_the_scene_needs() {
    let scene = load_any("repose-slot-ci", &[]).unwrap();
    let s = yade::generate(&scene, &ScriptOptions::default()).unwrap();
    assert!(s.text.contains("includeMoment=True"));
    assert!(s.text.contains("heapseg_roll()"));
    assert!(
        !s.text.contains("utils.facet"),
        "all walls are axis-aligned planes"
    );
    assert!(!s.text.contains("VTKRecorder"));
    assert!(!s.text.contains("SpheresFactory"));
    assert!(
        s.warnings
            .iter()
            .any(|w| w.contains("\"cdt\" has no YADE equivalent"))
    );
    let hopper = load_any("conical-hopper-ci", &[]).unwrap();
    let h = yade::generate(
        &hopper,
        &ScriptOptions {
            vtk: true,
            ..Default::default()
        },
    )
    .unwrap();
    assert!(h.text.contains("utils.facet"));
    assert!(h.text.contains("Ig2_Facet_Sphere_ScGeom"));
    assert!(h.text.contains("VTKRecorder"));
    // without rolling: no moment law, no fix-up runner
    let flat = load_any(
        "repose-slot-ci",
        &heapseg::scene::parse_overrides(&[
            "pairs.glass/glass.rolling_friction=0".to_string(),
            "pairs.glass/steel.rolling_friction=0".to_string(),
        ])
        .unwrap(),
    )
    .unwrap();
    let f = yade::generate(&flat, &ScriptOptions::default()).unwrap();
    assert!(f.text.contains("includeMoment=False"));
    assert!(!f.text.contains("heapseg_roll"));
}

const GOLDEN: &str = "tests/data/yade/frame_ok.txt";

#[test]
fn parser_reads_the_golden_frame_exactly() {
    let path = root().join(GOLDEN);
    let text = std::fs::read_to_string(&path).unwrap();
    let yf = parse_frame(&text, GOLDEN, Some(2)).unwrap();
    assert_eq!(yf.step, 4242);
    let f = yf.frame;
    assert_eq!(f.time, 0.12345678901234568);
    assert_eq!(f.len(), 3);
    // sorted by id
    assert_eq!(
        f.particles.iter().map(|p| p.id).collect::<Vec<_>>(),
        [0, 1, 7]
    );
    let p = f.particles[0];
    assert_eq!(p.species, 1);
    assert_eq!(p.radius, 1.0 / 3000.0);
    assert_eq!(p.position, [0.1 + 0.2, -1.5e-3, 2.0000000000000004]);
    assert_eq!(p.velocity, [0.0, -0.0, 1e-300]);
    assert_eq!(p.omega, Some([-12.5, 3.0e2, 0.0]));
    // and through the public reader of the analysis CLI
    assert_eq!(yade::read_frame(&path).unwrap(), f);
}

fn frame_text(rows: &[&str], count: usize) -> String {
    let mut s = format!(
        "# heapseg yade frame v1\n# time=0.5 step=10 particles={count}\nid species radius x y z vx vy vz wx wy wz\n"
    );
    for r in rows {
        s.push_str(r);
        s.push('\n');
    }
    s
}

#[test]
fn malformed_frames_are_parse_errors_with_line_numbers() {
    let good = "0 0 0.001 0 0 0 0 0 0 0 0 0";
    let cases: Vec<(String, usize, &str)> = vec![
        (String::new(), 1, "empty file"),
        (
            "id species\n".into(),
            1,
            "expected `# heapseg yade frame v1`",
        ),
        (
            "# heapseg yade frame v1\n".into(),
            2,
            "missing the `# time=",
        ),
        (
            "# heapseg yade frame v1\n# time=abc step=1 particles=0\n".into(),
            2,
            "time = `abc` is not a number",
        ),
        (
            "# heapseg yade frame v1\n# time=1 particles=0\n".into(),
            2,
            "missing step=",
        ),
        (
            "# heapseg yade frame v1\n# time=1 step=1 particles=0\nid x y\n".into(),
            3,
            "expected columns",
        ),
        (
            frame_text(&["0 0 0.001 0 0 0"], 1),
            4,
            "expected 12 fields, found 6",
        ),
        (
            frame_text(&[good, "1 0 0.001 0 0 zz 0 0 0 0 0 0"], 2),
            5,
            "z = `zz` is not a number",
        ),
        (
            frame_text(&[good, "1 5 0.001 0 0 0 0 0 0 0 0 0"], 2),
            5,
            "species 5 out of range",
        ),
        (
            frame_text(&["-1 0 0.001 0 0 0 0 0 0 0 0 0"], 1),
            4,
            "id `-1`",
        ),
        (frame_text(&[good, good], 2), 5, "duplicate particle id 0"),
        (
            frame_text(&["0 0 -0.001 0 0 0 0 0 0 0 0 0"], 1),
            4,
            "radius",
        ),
        (
            frame_text(&["0 0 0.001 nan 0 0 0 0 0 0 0 0"], 1),
            4,
            "not finite",
        ),
        (
            frame_text(&[good], 3),
            4,
            "announces 3 particles, the file holds 1",
        ),
    ];
    for (text, line, msg) in cases {
        match parse_frame(&text, "bad.txt", Some(2)) {
            Err(Error::Parse {
                file,
                line: l,
                message,
            }) => {
                assert_eq!(file, "bad.txt");
                assert_eq!(l, line, "{message} for {text:?}");
                assert!(message.contains(msg), "`{message}` should contain `{msg}`");
            }
            other => panic!("{text:?}: expected a parse error, got {other:?}"),
        }
    }
    // a missing file is an I/O error, not a panic
    assert!(yade::read_frame("/nonexistent/heapseg/final.txt").is_err());
}

#[test]
fn progress_and_version_lines() {
    use heapseg::engines::yade::output::{parse_progress, parse_version};
    let p = parse_progress("heapseg: step=120 time=0.0012 particles=7 ke=1.5e-6").unwrap();
    assert_eq!((p.step, p.particles), (120, 7));
    assert_eq!(p.time, 0.0012);
    assert!(parse_progress("heapseg: step=x time=1 particles=1 ke=0").is_none());
    assert!(parse_progress("heapseg: stop=duration").is_none());
    assert_eq!(
        parse_version("Welcome\nheapseg: yade-version= 2023.02a\n").as_deref(),
        Some("2023.02a")
    );
}

#[test]
fn cdt_variants_yade_cannot_run_are_refused() {
    for set in [
        &["pairs.glass/glass.rolling_arm=r-star"][..],
        &["pairs.glass/glass.rolling_omega=relative"][..],
        &[
            "pairs.glass/glass.rolling_model=cdt-explicit",
            "pairs.glass/steel.rolling_model=cdt-explicit",
        ][..],
    ] {
        let ov =
            heapseg::scene::parse_overrides(&set.iter().map(|s| s.to_string()).collect::<Vec<_>>())
                .unwrap();
        let scene = load_any("repose-slot-ci", &ov).unwrap();
        match yade::generate(&scene, &ScriptOptions::default()) {
            Err(Error::Input(m)) => assert!(
                m.starts_with("pairs glass/glass: ") && m.contains("has no YADE equivalent"),
                "{set:?}: {m}"
            ),
            Err(e) => panic!("{set:?}: expected an input error, got {e}"),
            Ok(_) => panic!("{set:?}: accepted"),
        }
    }
}
