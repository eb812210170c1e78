//! Ensembles that run in parallel, resume, and read stored references as raw frames, on
//! the tiny repose heap (`tests/data/tiny-repose.toml`, 681 particles):
//!
//! - `verify --jobs 1` and `--jobs 2` write the same `verify.json` and `verify.md` (the
//!   ensemble is ordered by seed and every run is deterministic whatever its threads);
//! - a verify started again after one seed's result was deleted runs only that seed,
//!   says it reuses the others, leaves their files untouched and writes the same table;
//!   `--seeds CASE=N` raises one case's count and runs only the new seeds;
//! - a stored reference of frames (`tests/data/reference/tiny-repose/liggghts`, 3 seeds
//!   of LIGGGHTS 3.8) is re-analysed ("Stored"), a legacy `summary.json` is used but
//!   labelled "legacy summary, not re-analysed";
//! - a corrupted stored frame or provenance is exit 2 naming the file, before anything
//!   runs;
//! - `reference regenerate` on live LIGGGHTS goes on past a run that dies (its log tail
//!   printed, exit 1, the rest stored), and run again runs only the missing seed, keeping
//!   the stored one; `--fresh` runs every seed again, to byte-identical frames (the
//!   reason keeping is sound); verify then re-analyses the stored frames to the same
//!   per-seed angles.

use assert_cmd::Command;
use std::path::{Path, PathBuf};

const SCENE: &str = "tests/data/tiny-repose.toml";
const STORED: &str = "tests/data/reference";

fn heapseg() -> Command {
    Command::cargo_bin("heapseg").unwrap()
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let p = e.path();
        if p.is_dir() {
            copy_dir(&p, &to.join(e.file_name()));
        } else {
            std::fs::copy(&p, to.join(e.file_name())).unwrap();
        }
    }
}

/// A reference root with the committed LIGGGHTS frames of the tiny heap and a legacy
/// YADE summary (the LIGGGHTS summary as it was once stored, with the tiny scene's hash).
fn reference_root(dir: &Path) -> PathBuf {
    let root = dir.join("reference");
    copy_dir(Path::new(STORED), &root);
    let s = heapseg::scene::load(SCENE, &[]).unwrap();
    let m = |mean: f64, sd: f64| serde_json::json!({"mean": mean, "ci95": 4.3 * sd / 3f64.sqrt(), "sd": sd, "n": 3});
    let legacy = serde_json::json!({
        "case": "tiny-repose",
        "engine": "yade",
        "engine_version": "2023.02a",
        "scene_hash": s.content_hash(),
        "seeds": [1, 2, 3],
        "command": "hand-written for the test",
        "date": "2026-12-17",
        "summary": {
            "angle_deg": m(32.2, 0.8),
            "segregation_index": null,
            "fine_fraction": [],
            "packing_fraction": m(0.355, 0.01),
            "wall_time_s": 100.0
        }
    });
    let ydir = root.join("tiny-repose/yade");
    std::fs::create_dir_all(&ydir).unwrap();
    std::fs::write(
        ydir.join("summary.json"),
        serde_json::to_string_pretty(&legacy).unwrap(),
    )
    .unwrap();
    root
}

/// `verify SCENE --engines native,liggghts,yade` against `root`, with `args`; returns
/// (exit code, stdout, stderr).
fn verify(root: &Path, out: &Path, args: &[&str]) -> (Option<i32>, String, String) {
    let o = heapseg()
        .args(["verify", SCENE, "--engines", "native,liggghts,yade"])
        .arg("--reference")
        .arg(root)
        .arg("--out")
        .arg(out)
        .args(args)
        .output()
        .unwrap();
    let (so, se) = (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    );
    println!("{so}\n{se}");
    (o.status.code(), so, se)
}

fn read(p: impl AsRef<Path>) -> String {
    std::fs::read_to_string(p.as_ref()).unwrap_or_else(|e| panic!("{}: {e}", p.as_ref().display()))
}

#[test]
fn jobs_do_not_change_the_verdicts_and_a_rerun_runs_only_what_is_missing() {
    let tmp = tempfile::tempdir().unwrap();
    let root = reference_root(tmp.path());
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    let (ca, _, ea) = verify(&root, &a, &["--seeds", "2", "--jobs", "1"]);
    let (cb, sb, eb) = verify(&root, &b, &["--seeds", "2", "--jobs", "2"]);
    // 2 native seeds against 3 stored: a verdict is reached or not, never a failure
    assert!(matches!(ca, Some(0) | Some(3)), "{ea}");
    assert_eq!(ca, cb);
    assert!(ea.contains("running 2 run(s), 1 at a time"), "{ea}");
    assert!(eb.contains("running 2 run(s), 2 at a time"), "{eb}");
    for seed in [1, 2] {
        assert!(
            eb.contains(&format!("finished: tiny-repose native seed {seed} in ")),
            "{eb}"
        );
    }
    let json_a = read(a.join("verify.json"));
    assert_eq!(json_a, read(b.join("verify.json")));
    assert_eq!(read(a.join("verify.md")), read(b.join("verify.md")));
    // where the numbers came from
    let md = read(a.join("verify.md"));
    assert!(
        md.contains("| tiny-repose | angle_of_repose_deg | liggghts | Stored | "),
        "{md}"
    );
    assert!(
        md.contains(
            "| tiny-repose | angle_of_repose_deg | yade | Stored (legacy summary, not re-analysed) |"
        ),
        "{md}"
    );
    assert!(
        sb.lines().any(|l| l.trim_start().starts_with("yade ")
            && l.contains(" stored (legacy summary, not re-analysed) ")),
        "{sb}"
    );
    let v: serde_json::Value = serde_json::from_str(&json_a).unwrap();
    let rows = v["rows"].as_array().unwrap();
    let lig = rows
        .iter()
        .find(|r| r["engine"] == "liggghts" && r["metric"] == "angle_of_repose_deg")
        .unwrap();
    assert_eq!(lig["source"], "stored");
    assert_eq!(lig["seeds"], serde_json::json!([2, 3]));
    let yade = rows.iter().find(|r| r["engine"] == "yade").unwrap();
    assert_eq!(yade["source"], "stored-legacy");
    // a legacy summary's packing is the old surface-box mean: never set against
    // today's bulk packing
    let yade_packing = rows
        .iter()
        .find(|r| r["engine"] == "yade" && r["metric"] == "packing_fraction")
        .unwrap();
    assert_eq!(yade_packing["verdict"], "not-compared", "{yade_packing}");
    assert!(
        yade_packing["note"]
            .as_str()
            .is_some_and(|n| n.contains("old surface-box mean")),
        "{yade_packing}"
    );

    // Resume: one seed's result gone, the other untouched.
    let native = b.join("tiny-repose/native");
    std::fs::remove_file(native.join("seed-2/result.json")).unwrap();
    let kept = native.join("seed-1/final.csv");
    let before = std::fs::metadata(&kept).unwrap().modified().unwrap();
    let (cc, sc, ec) = verify(&root, &b, &["--seeds", "2", "--jobs", "2"]);
    assert_eq!(cc, ca);
    assert!(
        ec.contains("tiny-repose / native: reusing 1 finished run(s), running 1"),
        "{ec}"
    );
    assert!(ec.contains("reused: tiny-repose native seed 1 "), "{ec}");
    assert!(
        ec.contains("finished: tiny-repose native seed 2 in "),
        "{ec}"
    );
    assert!(!ec.contains("finished: tiny-repose native seed 1 "), "{ec}");
    assert!(
        sc.lines()
            .any(|l| l.trim_start().starts_with("native ") && l.contains(" live (1 reused) ")),
        "{sc}"
    );
    assert_eq!(
        std::fs::metadata(&kept).unwrap().modified().unwrap(),
        before,
        "seed 1 ran again"
    );
    assert_eq!(read(b.join("verify.json")), json_a);

    // One case's own seed count (`--seeds CASE=N`): only the new seed runs, and the
    // row has 3 native seeds against the 3 stored.
    let (cd, _, ed) = verify(&root, &b, &["--seeds", "2", "--seeds", "tiny-repose=3"]);
    assert!(matches!(cd, Some(0) | Some(3)), "{ed}");
    assert!(
        ed.contains("tiny-repose / native: reusing 2 finished run(s), running 1"),
        "{ed}"
    );
    let v: serde_json::Value = serde_json::from_str(&read(b.join("verify.json"))).unwrap();
    let lig = v["rows"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["engine"] == "liggghts" && r["metric"] == "angle_of_repose_deg")
        .cloned()
        .unwrap();
    assert_eq!(lig["seeds"], serde_json::json!([3, 3]));
    // a case that is not in the verification is refused, naming the ones that are
    let (ce, _, ee) = verify(&root, &b, &["--seeds", "tiny-repos=3"]);
    assert_eq!(ce, Some(2));
    assert!(
        ee.contains("--seeds tiny-repos=3: no case \"tiny-repos\" in this verification; its cases are tiny-repose"),
        "{ee}"
    );
}

#[test]
fn a_corrupted_stored_reference_is_an_input_error_naming_the_file() {
    let tmp = tempfile::tempdir().unwrap();
    let root = reference_root(tmp.path());
    let frame = root.join("tiny-repose/liggghts/seed-2.csv.gz");
    let mut bytes = std::fs::read(&frame).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0x5a;
    std::fs::write(&frame, &bytes).unwrap();
    let out = tmp.path().join("out");
    let (code, _, err) = verify(&root, &out, &["--seeds", "2"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("seed-2.csv.gz") && err.contains("corrupted"),
        "{err}"
    );
    // nothing ran
    assert!(!out.join("tiny-repose/native").exists(), "{err}");

    // A frame that matches its checksum but is no gzip (the provenance edited to match).
    let prov_path = root.join("tiny-repose/liggghts/provenance.json");
    let garbage = b"not a gzip stream".to_vec();
    std::fs::write(&frame, &garbage).unwrap();
    let text = read(&prov_path);
    let mut p: serde_json::Value = serde_json::from_str(&text).unwrap();
    p["runs"][1]["sha256"] = heapseg::verify::reference::sha256_hex(&garbage).into();
    std::fs::write(&prov_path, serde_json::to_string(&p).unwrap()).unwrap();
    let (code, _, err) = verify(&root, &out, &["--seeds", "2"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("seed-2.csv.gz") && err.contains("gzip"),
        "{err}"
    );

    // A truncated provenance: exit 2 naming it.
    std::fs::write(&prov_path, &text.as_bytes()[..text.len() / 3]).unwrap();
    let (code, _, err) = verify(&root, &out, &["--seeds", "2"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("provenance.json:"), "{err}");

    // --jobs 0 is refused
    let (code, _, err) = verify(&root, &out, &["--jobs", "0"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("--jobs 0"), "{err}");
}

#[test]
fn regenerate_goes_on_past_a_dead_run_and_resumes_only_the_missing_seed() {
    if !heapseg::engines::Engine::Liggghts.available() {
        if std::env::var_os("CI").is_some() {
            panic!("CI is set but liggghts is not installed");
        }
        eprintln!("skipping: liggghts not installed and CI unset");
        return;
    }
    use std::os::unix::fs::PermissionsExt;
    let tmp = tempfile::tempdir().unwrap();
    let real = heapseg::engines::external::which("liggghts").unwrap();
    // LIGGGHTS itself, except that its first run dies after printing an error.
    let mark = tmp.path().join("died-once");
    let fake = tmp.path().join("liggghts-dies-once");
    std::fs::write(
        &fake,
        format!(
            "#!/bin/sh\nif [ \"$1\" != \"-h\" ] && [ ! -e '{m}' ]; then\n  touch '{m}'\n  echo 'LIGGGHTS (Version LIGGGHTS-PUBLIC 3.8.0, test wrapper)'\n  echo 'ERROR: the test wrapper killed this run on purpose'\n  exit 1\nfi\nexec '{r}' \"$@\"\n",
            m = mark.display(),
            r = real.display()
        ),
    )
    .unwrap();
    std::fs::set_permissions(&fake, std::fs::Permissions::from_mode(0o755)).unwrap();
    let root = tmp.path().join("reference");
    let out = tmp.path().join("runs");
    let regen = || {
        let o = heapseg()
            .args(["reference", "regenerate", SCENE, "--engines", "liggghts"])
            .args(["--seeds", "2", "--jobs", "1", "--reference"])
            .arg(&root)
            .arg("--out")
            .arg(&out)
            .env("HEAPSEG_LIGGGHTS", &fake)
            .output()
            .unwrap();
        let e = String::from_utf8_lossy(&o.stderr).into_owned();
        println!("{e}");
        (o.status.code(), e)
    };
    let (code, err) = regen();
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains("failed: tiny-repose liggghts seed 1 (the ensemble goes on)"),
        "{err}"
    );
    assert!(err.contains("--- last lines of its log ---"), "{err}");
    assert!(err.contains("killed this run on purpose"), "{err}");
    assert!(
        err.contains("finished: tiny-repose liggghts seed 2 in "),
        "{err}"
    );
    let prov = |root: &Path| {
        heapseg::verify::reference::read_provenance(
            &root.join("tiny-repose/liggghts/provenance.json"),
        )
        .unwrap()
    };
    let p = prov(&root);
    assert_eq!(p.seeds, [2]);
    assert_eq!(p.failed.len(), 1);
    assert_eq!(p.failed[0].seed, 1);
    assert!(p.failed[0].reason.contains("killed this run on purpose"));
    let seed2 = out.join("tiny-repose/liggghts/seed-2/final.csv");
    let before = std::fs::metadata(&seed2).unwrap().modified().unwrap();

    // Again: only seed 1 runs; seed 2 is kept from the reference the first call stored.
    let (code, err) = regen();
    assert_eq!(code, Some(0), "{err}");
    assert!(
        err.contains("tiny-repose / liggghts: keeping stored seeds [2] (same scene, inputs and liggghts version"),
        "{err}"
    );
    assert!(
        err.contains("finished: tiny-repose liggghts seed 1 in "),
        "{err}"
    );
    assert!(
        !err.contains("finished: tiny-repose liggghts seed 2 "),
        "{err}"
    );
    assert_eq!(
        std::fs::metadata(&seed2).unwrap().modified().unwrap(),
        before
    );
    let p = prov(&root);
    assert_eq!(p.seeds, [1, 2]);
    assert!(p.failed.is_empty());
    for r in &p.runs {
        assert_eq!(r.particles_removed, 0, "{r:?}");
        assert_eq!(r.particles_fed, r.particles_final);
    }
    assert!(read(root.join("tiny-repose/liggghts/PROVENANCE")).contains("reference regenerate"),);
    assert!(
        p.notes
            .iter()
            .any(|n| n.starts_with("seeds [2] kept from the reference of ")),
        "{:?}",
        p.notes
    );

    // Keeping is sound only because a code run again on the same deck writes the same
    // frame: seed 2 rerun from scratch (--fresh, another run directory) is byte-identical
    // to the stored one.
    let fresh_root = tmp.path().join("fresh-reference");
    copy_dir(&root, &fresh_root);
    let o = heapseg()
        .args(["reference", "regenerate", SCENE, "--engines", "liggghts"])
        .args(["--seeds", "2", "--jobs", "1", "--fresh", "--reference"])
        .arg(&fresh_root)
        .arg("--out")
        .arg(tmp.path().join("fresh-runs"))
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{e}");
    assert!(!e.contains("keeping stored seeds"), "{e}");
    assert!(
        e.contains("finished: tiny-repose liggghts seed 2 in "),
        "{e}"
    );
    let f = prov(&fresh_root);
    assert_eq!(f.seeds, [1, 2]);
    for (a, b) in p.runs.iter().zip(&f.runs) {
        assert_eq!(
            a.sha256, b.sha256,
            "seed {}: a rerun changed the frame",
            a.seed
        );
    }
    assert!(f.notes.is_empty(), "{:?}", f.notes);

    // verify re-analyses the stored frames: the per-seed angles of the runs themselves.
    let vout = tmp.path().join("verify");
    let o = heapseg()
        .args([
            "verify",
            SCENE,
            "--engines",
            "native,liggghts",
            "--seeds",
            "2",
        ])
        .arg("--reference")
        .arg(&root)
        .arg("--out")
        .arg(&vout)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(matches!(o.status.code(), Some(0) | Some(3)), "{stdout}");
    let outcomes: serde_json::Value =
        serde_json::from_str(&read(vout.join("outcomes.json"))).unwrap();
    let lig = outcomes[0][1]
        .as_array()
        .unwrap()
        .iter()
        .find(|o| o["engine"] == "liggghts")
        .unwrap();
    assert_eq!(lig["source"], "stored");
    for (k, seed) in [1, 2].iter().enumerate() {
        let m: serde_json::Value = serde_json::from_str(&read(out.join(format!(
            "tiny-repose/liggghts/seed-{seed}/analysis/metrics.json"
        ))))
        .unwrap();
        assert_eq!(lig["runs"][k]["seed"], *seed);
        assert_eq!(lig["runs"][k]["angle_deg"], m["angle_of_repose_deg"]);
    }
}

/// `reference regenerate` keeps a stored seed only when the reference was made from the
/// same scene, the same deck and the same engine version, and not imported; otherwise it
/// says why every seed runs again. (The committed tiny reference predates input
/// fingerprints, so it is rewritten here with today's.)
#[test]
fn a_stored_seed_is_kept_only_from_the_same_scene_inputs_and_engine_version() {
    use heapseg::engines::Engine;
    use heapseg::verify::reference::{keepable, read_provenance};
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().join("reference");
    copy_dir(Path::new(STORED), &root);
    let scene = heapseg::scene::load(SCENE, &[]).unwrap();
    let hash = scene.content_hash();
    let fp = Engine::Liggghts.input_fingerprint(&scene).unwrap();
    let pfile = root.join("tiny-repose/liggghts/provenance.json");
    let version = read_provenance(&pfile).unwrap().engine_version;
    let keep = |fp: &str, version: &str, seeds: &[u64]| {
        keepable(
            &root,
            "tiny-repose",
            Engine::Liggghts,
            &hash,
            Some(fp),
            Some(version),
            seeds,
        )
        .unwrap()
    };
    let edit = |f: &dyn Fn(&mut serde_json::Value)| {
        let mut v: serde_json::Value = serde_json::from_str(&read(&pfile)).unwrap();
        f(&mut v);
        std::fs::write(&pfile, serde_json::to_string_pretty(&v).unwrap()).unwrap();
    };

    // as committed: no fingerprint, so nothing is kept, and the reason is given
    let k = keep(&fp, &version, &[1, 2, 3]);
    assert!(k.runs.is_empty());
    assert!(
        k.not_kept[0].contains("input fingerprint (none) is not today's"),
        "{:?}",
        k.not_kept
    );

    // with today's fingerprint: the requested seeds it holds, with their frames
    edit(&|v| v["input_fingerprint"] = fp.clone().into());
    let k = keep(&fp, &version, &[2, 3, 4]);
    assert_eq!(k.runs.iter().map(|r| r.0).collect::<Vec<_>>(), [2, 3]);
    assert!(k.not_kept.is_empty(), "{:?}", k.not_kept);
    assert_eq!(k.runs[0].2.len(), 681);
    assert!(
        k.notes
            .last()
            .unwrap()
            .starts_with("seeds [2, 3] kept from the reference of 2026-12-17T18:48:44Z"),
        "{:?}",
        k.notes
    );

    // another deck, another engine version: nothing kept
    let k = keep("0000", &version, &[1]);
    assert!(k.runs.is_empty() && k.not_kept[0].contains("input fingerprint"));
    let k = keep(&fp, "LIGGGHTS-PUBLIC 3.8.1", &[1]);
    assert!(k.runs.is_empty(), "{:?}", k.runs.len());
    assert!(
        k.not_kept[0].contains("the installed one is LIGGGHTS-PUBLIC 3.8.1"),
        "{:?}",
        k.not_kept
    );

    // a corrupted frame runs again; the others are kept
    let f2 = root.join("tiny-repose/liggghts/seed-2.csv.gz");
    let mut bytes = std::fs::read(&f2).unwrap();
    bytes[40] ^= 0xff;
    std::fs::write(&f2, bytes).unwrap();
    let k = keep(&fp, &version, &[1, 2, 3]);
    assert_eq!(k.runs.iter().map(|r| r.0).collect::<Vec<_>>(), [1, 3]);
    assert!(
        k.not_kept[0].starts_with("seed 2 runs again: ") && k.not_kept[0].contains("SHA-256"),
        "{:?}",
        k.not_kept
    );

    // an imported reference (a user's own runs) is never kept
    edit(&|v| v["imported"] = true.into());
    let k = keep(&fp, &version, &[1]);
    assert!(k.runs.is_empty() && k.not_kept[0].contains("imported"));
}

// One pool for several ensembles (`verify` puts every case's live runs in one): the runs
// start longest first by the cost estimate, whatever the order of the ensembles, each
// ensemble's results come back in seed order, and a second call reuses every run.
#[test]
fn pooled_ensembles_start_the_longest_run_first_and_resume() {
    use heapseg::verify::ensemble::{Batch, EnsembleOptions, Event, run_batches};
    let dir = tempfile::tempdir().unwrap();
    let short = heapseg::scene::load(
        SCENE,
        &heapseg::scene::parse_overrides(&["run.duration=0.5".into(), "feed.stop=0.5".into()])
            .unwrap(),
    )
    .unwrap();
    let full = heapseg::scene::load(SCENE, &[]).unwrap();
    let (short_seeds, full_seeds) = ([1u64, 2], [1u64]);
    let (a, b) = (dir.path().join("short"), dir.path().join("full"));
    let batches = [
        Batch {
            engine: heapseg::engines::Engine::Native,
            scene: &short,
            seeds: &short_seeds,
            out: &a,
        },
        Batch {
            engine: heapseg::engines::Engine::Native,
            scene: &full,
            seeds: &full_seeds,
            out: &b,
        },
    ];
    let opts = EnsembleOptions::sequential(Some(1));
    let run = |events: &mut Vec<(usize, String)>| {
        run_batches(&batches, &opts, &mut |k, ev| match ev {
            Event::Finished(r) => events.push((k, format!("finished {}", r.seed))),
            Event::Reused(r) => events.push((k, format!("reused {}", r.seed))),
            Event::Failed { seed, error } => panic!("batch {k} seed {seed} failed: {error}"),
            _ => {}
        })
        .unwrap()
    };
    let mut first = Vec::new();
    let runs = run(&mut first);
    assert_eq!(
        first,
        vec![
            (1, "finished 1".to_string()),
            (0, "finished 1".to_string()),
            (0, "finished 2".to_string())
        ],
        "the full pour (the larger cost estimate) must start first, then the short one's seeds in order"
    );
    let seeds: Vec<Vec<u64>> = runs
        .iter()
        .map(|e| e.runs.iter().map(|r| r.seed).collect())
        .collect();
    assert_eq!(seeds, vec![vec![1, 2], vec![1]]);
    assert!(runs[0].runs[0].run.sim_time_s < 0.6 && runs[1].runs[0].run.sim_time_s > 1.0);
    let mut again = Vec::new();
    let reran = run(&mut again);
    assert_eq!(
        again,
        vec![
            (0, "reused 1".to_string()),
            (0, "reused 2".to_string()),
            (1, "reused 1".to_string())
        ]
    );
    for (x, y) in runs.iter().zip(&reran) {
        assert_eq!(y.reused, x.runs.len());
        for (p, q) in x.runs.iter().zip(&y.runs) {
            assert_eq!(p.heap.angle_of_repose_deg, q.heap.angle_of_repose_deg);
        }
    }
}
