//! `heapseg compare`: two ensembles of real frames (the stored LIGGGHTS and YADE
//! references, written by the real codes and kept as gzip-compressed frames) analysed by
//! the same code, with the verdicts of `verify`. The verdicts are known: the angle of
//! repose at μr 0.1 and 0.5 differs by ~5.5° in LIGGGHTS (it must come out `different`),
//! LIGGGHTS and YADE at μr 0.3 by ~0.3° over 20 and 5 seeds (`equivalent` at 2°).

use assert_cmd::Command;
use std::io::Read;
use std::path::{Path, PathBuf};

fn heapseg() -> Command {
    Command::cargo_bin("heapseg").unwrap()
}

fn frames(case: &str, engine: &str, seeds: std::ops::RangeInclusive<u64>) -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("reference")
        .join(case)
        .join(engine);
    seeds
        .map(|k| dir.join(format!("seed-{k}.csv.gz")))
        .collect()
}

fn gunzip(p: &Path) -> String {
    let mut s = String::new();
    flate2::read::GzDecoder::new(std::fs::File::open(p).unwrap())
        .read_to_string(&mut s)
        .unwrap();
    s
}

/// `compare --scene SCENE --a A... --b B... EXTRA... --out OUT`; (exit code, compare.json).
fn compare(
    scene: &str,
    a: &[PathBuf],
    b: &[PathBuf],
    extra: &[&str],
    out: &Path,
) -> (i32, serde_json::Value, String) {
    let mut c = heapseg();
    c.args(["compare", "--scene", scene, "--a"]).args(a);
    c.arg("--b").args(b).args(extra).arg("--out").arg(out);
    let o = c.output().unwrap();
    let code = o.status.code().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr).to_string();
    let json = std::fs::read_to_string(out.join("compare.json"))
        .map(|t| serde_json::from_str(&t).unwrap())
        .unwrap_or(serde_json::Value::Null);
    (code, json, stderr)
}

fn row<'a>(j: &'a serde_json::Value, metric: &str) -> &'a serde_json::Value {
    j["rows"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["metric"] == metric)
        .unwrap_or_else(|| panic!("no row {metric} in {j}"))
}

#[test]
fn a_real_difference_of_the_rolling_friction_comes_out_different() {
    let t = tempfile::tempdir().unwrap();
    let (code, j, _) = compare(
        "repose-slot-ci",
        &frames("repose-slot-ci-mu0.1", "liggghts", 1..=10),
        &frames("repose-slot-ci-mu0.5", "liggghts", 1..=10),
        &["--metrics", "angle"],
        t.path(),
    );
    let r = row(&j, "angle_of_repose_deg");
    assert_eq!(r["verdict"], "different", "{r}");
    let d = r["difference"].as_f64().unwrap();
    assert!((-7.5..-3.5).contains(&d), "difference {d}");
    assert!(r["difference_ci90"][1].as_f64().unwrap() < -2.0);
    assert_eq!(r["seeds"], serde_json::json!([10, 10]));
    assert_eq!(code, 1, "a different row exits 1");
    // only the asked metric
    assert_eq!(j["rows"].as_array().unwrap().len(), 1);
}

#[test]
fn liggghts_and_yade_at_the_same_rolling_friction_are_equivalent_and_the_numbers_are_the_runs() {
    let t = tempfile::tempdir().unwrap();
    let a = frames("repose-slot-ci-mu0.3", "liggghts", 1..=20);
    let b = frames("repose-slot-ci-mu0.3", "yade", 1..=5);
    let (code, j, _) = compare("repose-slot-ci", &a, &b, &["--metrics", "angle"], t.path());
    let r = row(&j, "angle_of_repose_deg");
    assert_eq!(r["verdict"], "equivalent", "{r}");
    assert_eq!(code, 0);
    // the difference is that of the per-run angles listed, seeds from the file names
    let angles = |side: &str| -> Vec<f64> {
        j[side]["runs"]
            .as_array()
            .unwrap()
            .iter()
            .map(|m| m["angle_of_repose_deg"].as_f64().unwrap())
            .collect()
    };
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let (aa, bb) = (angles("a"), angles("b"));
    assert_eq!((aa.len(), bb.len()), (20, 5));
    let d = r["difference"].as_f64().unwrap();
    assert!((d - (mean(&aa) - mean(&bb))).abs() < 1e-12);
    let seeds: Vec<u64> = j["a"]["runs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m["seed"].as_u64().unwrap())
        .collect();
    assert_eq!(seeds, (1..=20).collect::<Vec<_>>(), "sorted by seed");
    // one run's angle is what `heapseg analyze` gives for the same file
    let one = t.path().join("one");
    heapseg()
        .args(["analyze", "--scene", "repose-slot-ci", "--out"])
        .arg(&one)
        .arg(&b[2])
        .assert()
        .success();
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(one.join("metrics.json")).unwrap()).unwrap();
    let seed3 = j["b"]["runs"]
        .as_array()
        .unwrap()
        .iter()
        .find(|m| m["seed"] == 3)
        .unwrap();
    assert_eq!(
        seed3["angle_of_repose_deg"].as_f64().unwrap(),
        m["angle_of_repose_deg"].as_f64().unwrap()
    );
    // the other outputs are there
    for f in ["compare.md", "runs.csv"] {
        assert!(t.path().join(f).is_file(), "{f}");
    }
    let csv = std::fs::read_to_string(t.path().join("runs.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 25);
}

#[test]
fn segregation_rows_profiles_and_pairing() {
    let t = tempfile::tempdir().unwrap();
    let case = "segregation-slot-case1-ci";
    let a = frames(case, "liggghts", 1..=10);
    let b = frames(case, "yade", 1..=10);
    let (code, j, _) = compare(case, &a, &b, &["--paired"], t.path());
    for m in ["segregation_index", "fine_fraction_box01"] {
        assert_eq!(row(&j, m)["paired"], true);
    }
    assert!(t.path().join("profiles.svg").is_file());
    // the paired difference is the mean of the per-seed differences
    let by_seed = |side: &str| -> Vec<(u64, f64)> {
        let mut v: Vec<(u64, f64)> = j[side]["runs"]
            .as_array()
            .unwrap()
            .iter()
            .map(|m| {
                (
                    m["seed"].as_u64().unwrap(),
                    m["segregation_index"].as_f64().unwrap(),
                )
            })
            .collect();
        v.sort_by_key(|x| x.0);
        v
    };
    let (sa, sb) = (by_seed("a"), by_seed("b"));
    let d: f64 = sa.iter().zip(&sb).map(|(x, y)| x.1 - y.1).sum::<f64>() / 10.0;
    let got = row(&j, "segregation_index")["difference"].as_f64().unwrap();
    assert!((got - d).abs() < 1e-12);
    assert!(
        code == 0 || code == 1 || code == 3,
        "a verdict exit code, not {code}"
    );
    // pairing needs the same seeds on both sides
    let t2 = tempfile::tempdir().unwrap();
    let (code, _, err) = compare(case, &a, &b[..9], &["--paired"], t2.path());
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("only in") && err.contains("[10]"), "{err}");
    assert!(
        !t2.path().join("compare.json").exists(),
        "nothing written on bad input"
    );
}

#[test]
fn a_run_that_lost_particles_is_excluded_and_fails_the_comparison() {
    let t = tempfile::tempdir().unwrap();
    let case = "repose-slot-ci-mu0.3";
    let mut b = frames(case, "yade", 1..=5);
    // seed 5 with 40 particles gone, as a plain CSV in a directory named after its seed
    let text = gunzip(&b[4]);
    let kept: Vec<&str> = text.lines().take(text.lines().count() - 40).collect();
    let dir = t.path().join("seed-5");
    std::fs::create_dir(&dir).unwrap();
    std::fs::write(dir.join("frame.csv"), kept.join("\n") + "\n").unwrap();
    b[4] = dir.join("frame.csv");
    let a = frames(case, "liggghts", 1..=10);
    let out = t.path().join("out");
    let (code, j, err) = compare("repose-slot-ci", &a, &b, &["--metrics", "angle"], &out);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("excluded for lost particles"), "{err}");
    let ex = j["b"]["excluded"][0].as_str().unwrap();
    assert!(
        ex.contains("908 particles fed, 868 in the frame, 40 lost"),
        "{ex}"
    );
    assert_eq!(row(&j, "angle_of_repose_deg")["seeds"][1], 4);
    // kept on request, with a note
    let out2 = t.path().join("out2");
    let (_, j, _) = compare(
        "repose-slot-ci",
        &a,
        &b,
        &["--metrics", "angle", "--keep-lost"],
        &out2,
    );
    assert_eq!(row(&j, "angle_of_repose_deg")["seeds"][1], 5);
    assert_eq!(j["b"]["kept_lost"].as_array().unwrap().len(), 1);
}

#[test]
fn run_directories_give_seed_and_engine_and_bad_inputs_are_named() {
    let t = tempfile::tempdir().unwrap();
    let case = "repose-slot-ci-mu0.3";
    let src = frames(case, "liggghts", 1..=3);
    // three "heapseg run" directories: final.csv and a metrics.json with seed and engine
    let mut runs = Vec::new();
    for (k, f) in src.iter().enumerate() {
        let d = t.path().join(format!("run{k}"));
        std::fs::create_dir(&d).unwrap();
        std::fs::write(d.join("final.csv"), gunzip(f)).unwrap();
        std::fs::write(
            d.join("metrics.json"),
            format!("{{\"engine\": \"liggghts\", \"seed\": {}}}", k + 1),
        )
        .unwrap();
        runs.push(d);
    }
    let b = frames(case, "yade", 1..=3);
    let out = t.path().join("out");
    let (_, j, _) = compare("repose-slot-ci", &runs, &b, &["--metrics", "angle"], &out);
    assert_eq!(j["a"]["label"], "liggghts", "label from metrics.json");
    assert_eq!(j["a"]["runs"][0]["seed_from"], "metrics.json");
    assert_eq!(j["b"]["runs"][0]["seed_from"], "path");
    // a seed twice on one side
    let dup = vec![runs[0].clone(), src[0].clone()];
    let (code, _, err) = compare("repose-slot-ci", &dup, &b, &[], &t.path().join("o2"));
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("seed 1 twice"), "{err}");
    // a metrics.json whose seed is not a number names the file and the key
    std::fs::write(runs[1].join("metrics.json"), "{\"seed\": \"two\"}").unwrap();
    let (code, _, err) = compare("repose-slot-ci", &runs, &b, &[], &t.path().join("o3"));
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("metrics.json") && err.contains("`seed`"),
        "{err}"
    );
    // a missing file is named
    let gone = vec![t.path().join("nope.csv"), src[0].clone()];
    let (code, _, err) = compare("repose-slot-ci", &gone, &b, &[], &t.path().join("o4"));
    assert_ne!(code, 0);
    assert!(err.contains("nope.csv"), "{err}");
    // an unknown metric
    let (code, _, err) = compare(
        "repose-slot-ci",
        &src,
        &b,
        &["--metrics", "slope"],
        &t.path().join("o5"),
    );
    assert_eq!(code, 2);
    assert!(err.contains("--metrics slope"), "{err}");
}

#[test]
fn a_stored_reference_directory_stands_for_its_seeds() {
    let t = tempfile::tempdir().unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("reference/repose-slot-ci-mu0.3");
    let (code, j, err) = compare(
        "repose-slot-ci",
        &[root.join("liggghts")],
        &[root.join("yade")],
        &["--metrics", "angle"],
        &t.path().join("dirs"),
    );
    assert_eq!(code, 0, "{err}");
    assert_eq!(j["a"]["label"], "liggghts");
    assert_eq!(j["b"]["label"], "yade");
    assert_eq!(j["a"]["runs"][0]["seed_from"], "provenance.json");
    assert_eq!(j["a"]["runs"].as_array().unwrap().len(), 20);
    // the same frames given one by one give the same numbers
    let (_, k, _) = compare(
        "repose-slot-ci",
        &frames("repose-slot-ci-mu0.3", "liggghts", 1..=20),
        &frames("repose-slot-ci-mu0.3", "yade", 1..=5),
        &["--metrics", "angle"],
        &t.path().join("files"),
    );
    assert_eq!(
        row(&j, "angle_of_repose_deg")["difference_ci90"],
        row(&k, "angle_of_repose_deg")["difference_ci90"]
    );
}
