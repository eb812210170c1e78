//! Parsers that cannot be broken (issue 15): generated corruptions of the real files
//! under `tests/data/` and `reference/` — truncation at any byte, flipped, inserted and
//! deleted bytes, numbers replaced by NaN/inf/huge/negative values, lines duplicated,
//! dropped or swapped, non-UTF-8 — fed to every reader through its file entry point.
//!
//! Each property asserts: no panic; an `Err` is bad input (exit code 2) whose message
//! names the file (and, for a parse error, a line inside the file); an `Ok` holds only
//! finite numbers, positive radii and unique ids where the format demands them.
//!
//! Case counts: 1000 per property, 9 properties, 9 000 cases in all (a few seconds in
//! the test profile; `PROPTEST_CASES=20000` explores further and passed at the time of
//! writing). Failures proptest finds are kept in `robust_parsers.proptest-regressions`
//! and replayed first.

use heapseg::error::Error;
use heapseg::formats::{self, ReadOptions};
use heapseg::frame::Frame;
use heapseg::scene::{self, Scene};
use heapseg::slm::SlmParams;
use proptest::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

const CASES: u32 = 1000;

/// Replacements for a number token.
const NUMBERS: &[&str] = &[
    "nan",
    "NaN",
    "inf",
    "-inf",
    "+inf",
    "infinity",
    "1e309",
    "-1e400",
    "1e300",
    "-1e300",
    "1e-320",
    "0",
    "-0",
    "-1",
    "-0.001",
    "1.5",
    "99999999999999999999",
    "18446744073709551615",
    "18446744073709551616",
    "9223372036854775807",
    "-9223372036854775808",
    "4294967296",
    "1e18",
    "",
    "0x10",
    "1_000",
    "--1",
    "1e",
    ".",
];

/// One corruption of a file's bytes.
#[derive(Debug, Clone)]
enum Mutation {
    Truncate(prop::sample::Index),
    Flip(prop::sample::Index, u8),
    Insert(prop::sample::Index, Vec<u8>),
    Delete(prop::sample::Index, usize),
    Number(prop::sample::Index, &'static str),
    DuplicateLine(prop::sample::Index),
    DeleteLine(prop::sample::Index),
    SwapLines(prop::sample::Index, prop::sample::Index),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let idx = any::<prop::sample::Index>;
    let insert_bytes = prop_oneof![
        prop::collection::vec(any::<u8>(), 1..8),
        prop::sample::select(vec![
            b"\n".to_vec(),
            b"\r\n".to_vec(),
            b" ".to_vec(),
            b"\t".to_vec(),
            b",".to_vec(),
            b"#".to_vec(),
            b"=".to_vec(),
            b"[".to_vec(),
            b"\"".to_vec(),
            b"-".to_vec(),
            b"\xff\xfe".to_vec(),
            b"\xc3".to_vec(),
            b"\0".to_vec(),
            "é".as_bytes().to_vec(),
            b"ITEM: ATOMS".to_vec(),
            b"ITEM: TIMESTEP\n".to_vec(),
        ]),
    ];
    prop_oneof![
        2 => idx().prop_map(Mutation::Truncate),
        2 => (idx(), any::<u8>()).prop_map(|(i, b)| Mutation::Flip(i, b)),
        1 => (idx(), insert_bytes).prop_map(|(i, b)| Mutation::Insert(i, b)),
        1 => (idx(), 1usize..64).prop_map(|(i, n)| Mutation::Delete(i, n)),
        4 => (idx(), prop::sample::select(NUMBERS)).prop_map(|(i, s)| Mutation::Number(i, s)),
        1 => idx().prop_map(Mutation::DuplicateLine),
        1 => idx().prop_map(Mutation::DeleteLine),
        1 => (idx(), idx()).prop_map(|(a, b)| Mutation::SwapLines(a, b)),
    ]
}

/// Byte ranges of the number-like tokens of `b` (runs of digits, signs, '.', 'e').
fn number_tokens(b: &[u8]) -> Vec<(usize, usize)> {
    let is = |c: u8| c.is_ascii_digit() || matches!(c, b'.' | b'-' | b'+' | b'e' | b'E');
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if is(b[i]) && (i == 0 || !b[i - 1].is_ascii_alphanumeric() && b[i - 1] != b'_') {
            let s = i;
            while i < b.len() && is(b[i]) {
                i += 1;
            }
            if b[s..i].iter().any(u8::is_ascii_digit) {
                out.push((s, i));
            }
        } else {
            i += 1;
        }
    }
    out
}

/// (start, end including the newline) of each line.
fn line_ranges(b: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut s = 0;
    for (i, &c) in b.iter().enumerate() {
        if c == b'\n' {
            out.push((s, i + 1));
            s = i + 1;
        }
    }
    if s < b.len() {
        out.push((s, b.len()));
    }
    out
}

fn apply(mut b: Vec<u8>, m: &Mutation) -> Vec<u8> {
    match m {
        Mutation::Truncate(i) => {
            let n = i.index(b.len() + 1);
            b.truncate(n);
        }
        Mutation::Flip(i, x) => {
            if !b.is_empty() {
                let k = i.index(b.len());
                b[k] = *x;
            }
        }
        Mutation::Insert(i, bytes) => {
            let k = i.index(b.len() + 1);
            b.splice(k..k, bytes.iter().copied());
        }
        Mutation::Delete(i, n) => {
            if !b.is_empty() {
                let k = i.index(b.len());
                let e = (k + n).min(b.len());
                b.drain(k..e);
            }
        }
        Mutation::Number(i, s) => {
            let t = number_tokens(&b);
            if !t.is_empty() {
                let (s0, e0) = t[i.index(t.len())];
                b.splice(s0..e0, s.bytes());
            }
        }
        Mutation::DuplicateLine(i) => {
            let l = line_ranges(&b);
            if !l.is_empty() {
                let (s, e) = l[i.index(l.len())];
                let mut line = b[s..e].to_vec();
                if line.last() != Some(&b'\n') {
                    line.insert(0, b'\n');
                }
                b.splice(e..e, line);
            }
        }
        Mutation::DeleteLine(i) => {
            let l = line_ranges(&b);
            if !l.is_empty() {
                let (s, e) = l[i.index(l.len())];
                b.drain(s..e);
            }
        }
        Mutation::SwapLines(i, j) => {
            let l = line_ranges(&b);
            if l.len() >= 2 {
                let (a, c) = (i.index(l.len()), j.index(l.len()));
                let (a, c) = (a.min(c), a.max(c));
                if a != c {
                    let la = b[l[a].0..l[a].1].to_vec();
                    let lc = b[l[c].0..l[c].1].to_vec();
                    let mut out = b[..l[a].0].to_vec();
                    out.extend_from_slice(&lc);
                    out.extend_from_slice(&b[l[a].1..l[c].0]);
                    out.extend_from_slice(&la);
                    out.extend_from_slice(&b[l[c].1..]);
                    b = out;
                }
            }
        }
    }
    b
}

fn mutations() -> impl Strategy<Value = Vec<Mutation>> {
    prop::collection::vec(mutation(), 1..4)
}

fn read(path: &str) -> Vec<u8> {
    std::fs::read(path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

fn scratch() -> &'static Path {
    static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();
    DIR.get_or_init(|| tempfile::tempdir().unwrap()).path()
}

/// Write `bytes` to a fresh file named like `seed` (the extension matters to no reader,
/// but keeps messages readable).
fn write_case(seed: &str, bytes: &[u8]) -> PathBuf {
    use std::sync::atomic::{AtomicUsize, Ordering};
    static N: AtomicUsize = AtomicUsize::new(0);
    let name = Path::new(seed).file_name().unwrap().to_string_lossy();
    let p = scratch().join(format!("{}-{name}", N.fetch_add(1, Ordering::Relaxed)));
    std::fs::write(&p, bytes).unwrap();
    p
}

/// An `Err` must be bad input naming the file, and a parse error must name a line
/// within the file (line 0 means "no line": allowed only for whole-file problems).
fn check_err(e: &Error, path: &Path, bytes: &[u8]) -> Result<(), TestCaseError> {
    let msg = e.to_string();
    prop_assert!(
        e.is_input(),
        "not a bad-input error (exit {}): {msg}",
        e.exit_code()
    );
    let name = path.display().to_string();
    prop_assert!(msg.contains(&name), "error does not name {name}: {msg}");
    if let Error::Parse { line, .. } = e {
        let lines = bytes.iter().filter(|&&c| c == b'\n').count() + 1;
        prop_assert!(
            *line <= lines + 1,
            "line {line} beyond the file's {lines} lines: {msg}"
        );
    }
    Ok(())
}

/// An `Ok` frame: finite numbers, positive radii, unique ids, species in range.
fn check_frame(f: &Frame, n_species: Option<usize>) -> Result<(), TestCaseError> {
    prop_assert!(f.time.is_finite(), "time {}", f.time);
    let mut ids = std::collections::HashSet::new();
    for p in &f.particles {
        let nums = p
            .position
            .iter()
            .chain(&p.velocity)
            .chain(p.omega.iter().flatten());
        for v in nums.chain(std::iter::once(&p.radius)) {
            prop_assert!(v.is_finite(), "particle {}: {v} in {p:?}", p.id);
        }
        prop_assert!(p.radius > 0.0, "particle {}: radius {}", p.id, p.radius);
        prop_assert!(ids.insert(p.id), "particle id {} twice", p.id);
        if let Some(n) = n_species {
            prop_assert!((p.species as usize) < n, "species {} of {n}", p.species);
        }
    }
    Ok(())
}

fn readers_scene() -> &'static Scene {
    static S: OnceLock<Scene> = OnceLock::new();
    S.get_or_init(|| scene::load("tests/data/readers/scene.toml", &[]).unwrap())
}

/// Seeds that `formats::read` detects by content.
const READER_SEEDS: &[&str] = &[
    "tests/data/liggghts/single_frame.csv",
    "tests/data/liggghts/single_frame.dump",
    "tests/data/liggghts/multi_frame_2ranks.dump",
    "tests/data/yade/frame_ok.txt",
    "tests/data/readers/liggghts/pour.dump",
    "tests/data/readers/liggghts/scaled.dump",
    "tests/data/readers/liggghts/unwrapped.dump",
    "tests/data/readers/liggghts/pour_100000.vtk",
    "tests/data/readers/liggghts/pour_100000.vtu",
    "tests/data/readers/liggghts/pour_0.vtu",
    "tests/data/readers/yade/text.txt",
    "tests/data/readers/yade/textExt_matId.txt",
    "tests/data/readers/yade/textExt_id_matId.txt",
    "tests/data/readers/yade/textExt_attrs.txt",
    "tests/data/readers/yade/pour-spheres.200000.vtu",
];

#[test]
fn every_seed_reads_unmutated() {
    for s in READER_SEEDS {
        let l = formats::read(Path::new(s), readers_scene(), &ReadOptions::default())
            .unwrap_or_else(|e| panic!("{s}: {e}"));
        assert!(
            !l.frame.particles.is_empty() || s.ends_with("pour_0.vtu"),
            "{s}"
        );
    }
    assert!(SlmParams::from_toml_str(SLM_2D, "p").is_ok());
    assert!(SlmParams::from_toml_str(SLM_3D, "p").is_ok());
}

fn check_read(seed: &str, bytes: Vec<u8>) -> Result<(), TestCaseError> {
    let path = write_case(seed, &bytes);
    let scene = readers_scene();
    match formats::read(&path, scene, &ReadOptions::default()) {
        Ok(l) => check_frame(&l.frame, Some(scene.species.len()))?,
        Err(e) => check_err(&e, &path, &bytes)?,
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: CASES, ..ProptestConfig::default() })]

    /// `formats::read` (detect + every reader) on corrupted real files of every format.
    #[test]
    fn formats_read_survives_corruption(
        seed in prop::sample::select(READER_SEEDS),
        ms in mutations(),
    ) {
        let bytes = ms.iter().fold(read(seed), apply);
        check_read(seed, bytes)?;
    }

    /// The same corruptions with the format forced (the reader runs on whatever it is
    /// given, not only on what detection sends it), and a generic table with columns.
    #[test]
    fn forced_formats_survive_corruption(
        seed in prop::sample::select(READER_SEEDS),
        ms in mutations(),
        fmt in prop::sample::select(vec![
            formats::Format::Heapseg,
            formats::Format::Liggghts,
            formats::Format::Vtk,
            formats::Format::Yade,
            formats::Format::Csv,
        ]),
    ) {
        let bytes = ms.iter().fold(read(seed), apply);
        let path = write_case(seed, &bytes);
        let columns = (fmt == formats::Format::Csv)
            .then(|| formats::ColumnMap::parse("x=3,y=4,z=5,r=2,id=0,species=1").unwrap());
        let opts = ReadOptions { format: Some(fmt), columns, ..ReadOptions::default() };
        let scene = readers_scene();
        match formats::read(&path, scene, &opts) {
            Ok(l) => check_frame(&l.frame, Some(scene.species.len()))?,
            Err(e) => check_err(&e, &path, &bytes)?,
        }
    }

    /// heapseg's CSV frame reader on its own.
    #[test]
    fn frame_csv_survives_corruption(ms in mutations()) {
        let seed = "tests/data/liggghts/single_frame.csv";
        let bytes = ms.iter().fold(read(seed), apply);
        let path = write_case(seed, &bytes);
        match Frame::read_csv(&path) {
            Ok(f) => check_frame(&f, None)?,
            Err(e) => check_err(&e, &path, &bytes)?,
        }
    }

    /// The strict reader of heapseg's own LIGGGHTS decks.
    #[test]
    fn liggghts_deck_dump_survives_corruption(
        seed in prop::sample::select(vec![
            "tests/data/liggghts/single_frame.dump",
            "tests/data/liggghts/multi_frame_2ranks.dump",
        ]),
        ms in mutations(),
    ) {
        let bytes = ms.iter().fold(read(seed), apply);
        let path = write_case(seed, &bytes);
        let file = path.display().to_string();
        match heapseg::engines::liggghts::dump::read_dump(&path) {
            Ok(frames) => {
                for d in frames {
                    match d.to_frame(1e-6, 2, &file) {
                        Ok(f) => check_frame(&f, Some(2))?,
                        Err(e) => check_err(&e, &path, &bytes)?,
                    }
                }
            }
            Err(e) => check_err(&e, &path, &bytes)?,
        }
    }

    /// The frame files of heapseg's generated YADE script.
    #[test]
    fn yade_frame_survives_corruption(ms in mutations()) {
        let seed = "tests/data/yade/frame_ok.txt";
        let bytes = ms.iter().fold(read(seed), apply);
        let path = write_case(seed, &bytes);
        match heapseg::engines::yade::output::read_yade_frame(&path, Some(2)) {
            Ok(f) => check_frame(&f.frame, Some(2))?,
            Err(e) => check_err(&e, &path, &bytes)?,
        }
    }
}

/// Every scene number, recursively, must be finite in an accepted scene.
fn finite_toml(v: &toml::Value, at: &str) -> Result<(), TestCaseError> {
    match v {
        toml::Value::Float(x) => prop_assert!(x.is_finite(), "{at} = {x}"),
        toml::Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                finite_toml(x, &format!("{at}[{i}]"))?;
            }
        }
        toml::Value::Table(t) => {
            for (k, x) in t {
                finite_toml(x, &format!("{at}.{k}"))?;
            }
        }
        _ => {}
    }
    Ok(())
}

fn check_scene(s: &Scene) -> Result<(), TestCaseError> {
    let v: toml::Value =
        toml::from_str(&s.to_toml()).map_err(|e| TestCaseError::fail(e.to_string()))?;
    finite_toml(&v, "scene")?;
    // an accepted scene has a usable time step
    if let Some(dt) = s.time_step() {
        prop_assert!(dt.is_finite() && dt > 0.0, "time step {dt}");
    }
    Ok(())
}

fn scene_seeds() -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir("reference/scenes")
        .unwrap()
        .map(|e| e.unwrap().path().display().to_string())
        .filter(|p| p.ends_with(".toml"))
        .collect();
    v.push("tests/data/tiny-repose.toml".into());
    v.push("tests/data/readers/scene.toml".into());
    v.sort();
    v
}

/// Keys a `--set` may name (valid ones and near misses).
const SET_KEYS: &[&str] = &[
    "run.duration",
    "run.time_step",
    "run.time_step_fraction",
    "run.seed",
    "run.output_interval",
    "run.skin",
    "run.settle.kinetic_energy",
    "feed.mixing_ratio",
    "feed.volume_rate",
    "feed.start",
    "feed.stop",
    "feed.velocity",
    "feed.region.min",
    "feed.region.max.2",
    "feed.tank.clearance_min",
    "domain.min",
    "domain.max.0",
    "gravity",
    "gravity.2",
    "dimension",
    "plane_y",
    "species.0.diameter",
    "species.coarse.diameter",
    "species.9.diameter",
    "materials.0.density",
    "materials.glass.youngs_modulus",
    "materials.0.poisson_ratio",
    "pairs.0.restitution",
    "pairs.glass/glass.friction",
    "pairs.0.rolling_friction",
    "pairs.0.rolling_model",
    "walls.0.normal",
    "walls.0.velocity",
    "analysis.boxes.count",
    "analysis.heap_line.direction",
    "name",
    "name.x",
    "",
    ".",
    "run..duration",
    "materials.18446744073709551616.density",
];

fn set_value() -> impl Strategy<Value = String> {
    prop_oneof![
        prop::sample::select(NUMBERS).prop_map(str::to_string),
        any::<f64>().prop_map(|x| format!("{x:e}")),
        any::<i64>().prop_map(|x| x.to_string()),
        prop::sample::select(vec![
            "[nan, 0, 0]",
            "[1e300, 1e300, 1e300]",
            "[0, 0, 0]",
            "[-1, -1, -1]",
            "[1, 2]",
            "[]",
            "true",
            "\"cdt\"",
            "\"none\"",
            "{a = 1}",
            "'unterminated",
            "\"\u{0}\"",
            "=",
        ])
        .prop_map(str::to_string),
        "\\PC{0,12}",
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1000, ..ProptestConfig::default() })]

    /// Scene TOML files (every reference scene and the test scenes) corrupted.
    #[test]
    fn scene_toml_survives_corruption(
        seed in prop::sample::select(scene_seeds()),
        ms in mutations(),
    ) {
        let bytes = ms.iter().fold(read(&seed), apply);
        let path = write_case(&seed, &bytes);
        match scene::load(&path, &[]) {
            Ok(s) => check_scene(&s)?,
            Err(e) => check_err(&e, &path, &bytes)?,
        }
    }

    /// `--set KEY=VALUE` with keys valid and not, values extreme and malformed.
    #[test]
    fn set_overrides_survive_anything(
        seed in prop::sample::select(scene_seeds()),
        sets in prop::collection::vec(
            (prop::sample::select(SET_KEYS), set_value(), any::<bool>()),
            1..4,
        ),
    ) {
        let items: Vec<String> = sets
            .iter()
            .map(|(k, v, eq)| if *eq { format!("{k}={v}") } else { format!("{k}{v}") })
            .collect();
        let text = String::from_utf8(read(&seed)).unwrap();
        let ov = match scene::parse_overrides(&items) {
            Ok(o) => o,
            Err(e) => {
                prop_assert!(e.is_input(), "{e}");
                prop_assert!(e.to_string().contains("--set"), "{e}");
                return Ok(());
            }
        };
        match scene::load_str(&text, &seed, &ov) {
            Ok(s) => check_scene(&s)?,
            Err(e) => {
                prop_assert!(e.is_input(), "exit {}: {e}", e.exit_code());
                let m = e.to_string();
                prop_assert!(m.contains(&seed) || m.contains("--set"), "{m}");
            }
        }
    }
}

const SLM_2D: &str = r#"
dimension = 2
mixing_ratio = 0.2
feed_rate = 4.2e-5
layer_thickness = 5.0e-3
heap_length = 0.30
width = 0.10
repose_angle = 30.0
penetration_rate = 1.0e-3
velocity_ratio = 0.2
packing_rate = 0.0
voidage_remained = 0.5
voidage_segregating = 0.5
voidage_separated = 0.5

[numerics]
cells = 60
end_time = 2.0
output_times = [1.0, 2.0]
"#;

const SLM_3D: &str = r#"
dimension = 3
mixing_ratio = 0.1
feed_rate = 3.17e-6
layer_thickness = 4.0e-3
heap_length = 0.25
feeder_opening = 0.02
repose_angle = 32.5
velocity_ratio = 0.5
packing_rate = 1.0e-4
voidage_remained = 0.4
voidage_segregating = 0.45
voidage_separated = 0.42
voidage_packed = 0.38

[correlation]
a = 0.1
b = 1.2
p = 2.0
size_ratio = 0.5
coarse_diameter = 2.0e-3

[numerics]
cells = 80
rtol = 1e-5
atol = 1e-7
end_time = 3.0
output_times = [1.0, 3.0]
exhaustion_thickness = 1e-3
scheme = "upwind"
"#;

fn check_slm(p: &SlmParams) -> Result<(), TestCaseError> {
    let v = serde_json::to_value(p).map_err(|e| TestCaseError::fail(e.to_string()))?;
    // serde_json writes a non-finite float as null
    fn walk(v: &serde_json::Value, at: &str) -> Result<(), TestCaseError> {
        match v {
            serde_json::Value::Null => prop_assert!(false, "{at} is not finite"),
            serde_json::Value::Array(a) => {
                for (i, x) in a.iter().enumerate() {
                    walk(x, &format!("{at}[{i}]"))?;
                }
            }
            serde_json::Value::Object(o) => {
                for (k, x) in o {
                    walk(x, &format!("{at}.{k}"))?;
                }
            }
            _ => {}
        }
        Ok(())
    }
    walk(&v, "params")?;
    let q = p.penetration_rate();
    prop_assert!(q.is_finite() && q >= 0.0, "penetration rate {q}");
    let v0 = p.inlet_velocity();
    prop_assert!(v0.is_finite() && v0 > 0.0, "inlet velocity {v0}");
    Ok(())
}

fn reference_seeds() -> Vec<String> {
    // A legacy summary kept as a fixture (a copy of YADE's segregation case 2), so the
    // corruption test keeps a seed when the last one in `reference/` is regenerated as
    // frames.
    let mut v = vec!["tests/data/reference/legacy/summary.json".to_string()];
    for case in std::fs::read_dir("reference").unwrap() {
        let case = case.unwrap().path();
        if case.ends_with("scenes") {
            continue;
        }
        for eng in std::fs::read_dir(&case).unwrap() {
            let p = eng.unwrap().path().join("summary.json");
            if p.exists() {
                v.push(p.display().to_string());
            }
        }
    }
    v.sort();
    v
}

proptest! {
    #![proptest_config(ProptestConfig { cases: CASES, ..ProptestConfig::default() })]

    /// SLM parameter files (a 2D and a 3D one with a correlation) corrupted.
    #[test]
    fn slm_params_survive_corruption(
        seed in prop::sample::select(vec![SLM_2D, SLM_3D]),
        ms in mutations(),
    ) {
        let bytes = ms.iter().fold(seed.as_bytes().to_vec(), apply);
        let path = write_case("params.toml", &bytes);
        match SlmParams::from_file(&path) {
            Ok(p) => check_slm(&p)?,
            Err(e) => check_err(&e, &path, &bytes)?,
        }
    }

    /// Stored references (`reference/<case>/<engine>/summary.json`) corrupted, read the
    /// way `verify` reads them and the way `tradeoff --reference` does.
    #[test]
    fn stored_references_survive_corruption(
        seed in prop::sample::select(reference_seeds()),
        ms in mutations(),
    ) {
        let bytes = ms.iter().fold(read(&seed), apply);
        let root = scratch().join(format!("ref-{}", rand_id()));
        let dir = root.join("case").join("liggghts");
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("summary.json");
        std::fs::write(&path, &bytes).unwrap();
        match heapseg::verify::read_reference(&root, "case", heapseg::engines::Engine::Liggghts) {
            Ok(Some(r)) => check_summary(&r.summary)?,
            Ok(None) => prop_assert!(false, "the file is there"),
            Err(e) => check_err(&e, &path, &bytes)?,
        }
        match heapseg::studies::tradeoff::read_reference(&path) {
            Ok(r) => check_summary(&r.summary)?,
            Err(e) => check_err(&e, &path, &bytes)?,
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    /// A stored reference of frames with its `provenance.json` corrupted (the frames
    /// beside it intact), read the way `verify` reads it: the provenance and every frame
    /// it lists. Either the frames come out valid, or the error is bad input naming the
    /// provenance or one of the files in the reference directory; never a panic.
    #[test]
    fn stored_frames_references_survive_corruption(ms in mutations()) {
        const SRC: &str = "tests/data/reference/tiny-repose/liggghts";
        let bytes = ms.iter().fold(read(&format!("{SRC}/provenance.json")), apply);
        let root = scratch().join(format!("frames-{}", rand_id()));
        let dir = root.join("case").join("liggghts");
        std::fs::create_dir_all(&dir).unwrap();
        for k in 1..=3 {
            let f = format!("seed-{k}.csv.gz");
            std::os::unix::fs::symlink(
                std::fs::canonicalize(format!("{SRC}/{f}")).unwrap(),
                dir.join(&f),
            )
            .unwrap();
        }
        let path = dir.join("provenance.json");
        std::fs::write(&path, &bytes).unwrap();
        use heapseg::verify::reference::{self, Stored};
        let found = reference::find(&root, "case", heapseg::engines::Engine::Liggghts);
        match found {
            Ok(Some(Stored::Frames { dir: d, provenance })) => {
                for r in &provenance.runs {
                    match reference::read_frame(&d, r) {
                        Ok(f) => {
                            check_frame(&f, None)?;
                            prop_assert_eq!(f.len(), r.particles_final);
                        }
                        Err(e) => {
                            let msg = e.to_string();
                            prop_assert!(e.is_input(), "not bad input: {msg}");
                            prop_assert!(
                                msg.contains(&d.display().to_string()),
                                "error names no file of the reference: {msg}"
                            );
                        }
                    }
                }
            }
            Ok(other) => prop_assert!(false, "provenance.json is there: {other:?}"),
            Err(e) => check_err(&e, &path, &bytes)?,
        }
    }
}

fn rand_id() -> usize {
    use std::sync::atomic::{AtomicUsize, Ordering};
    static N: AtomicUsize = AtomicUsize::new(0);
    N.fetch_add(1, Ordering::Relaxed)
}

/// A summary read back: counts sane, NaN only where the format writes null for "no
/// value" (a confidence interval of one run), never an infinity.
fn check_summary(s: &heapseg::analysis::ensemble::EnsembleSummary) -> Result<(), TestCaseError> {
    let mut all = vec![s.angle_deg, s.packing_fraction];
    all.extend(s.segregation_index);
    all.extend(s.fine_fraction.iter().flatten().copied());
    for m in all {
        prop_assert!(
            !m.mean.is_infinite() && !m.ci95.is_infinite() && !m.sd.is_infinite(),
            "{m:?}"
        );
        prop_assert!(m.mean.is_finite() == (m.n >= 1), "mean {m:?}");
        prop_assert!(m.ci95.is_nan() || m.ci95 >= 0.0, "{m:?}");
        prop_assert!(m.sd.is_nan() || m.sd >= 0.0, "{m:?}");
    }
    prop_assert!(
        s.wall_time_s.is_finite() && s.wall_time_s >= 0.0,
        "wall time {}",
        s.wall_time_s
    );
    Ok(())
}
