//! Ensembles past one machine (`reference regenerate --emit slurm|parallel DIR`): the
//! emitted GNU parallel file runs for real here (Debian `parallel`) and `reference
//! import` gathers its dumps into a stored reference; the emitted Slurm script passes
//! `bash -n`, and its body runs for one array task with `SLURM_ARRAY_TASK_ID` set, as far
//! as a machine without Slurm allows. Skips (saying why) only when LIGGGHTS or GNU
//! parallel is absent and `CI` is unset.

mod common;
use assert_cmd::Command;
use common::{mini_heap_toml, require};
use predicates::prelude::*;
use std::path::Path;

/// The shared mini heap as a scene file.
fn scene_file(dir: &Path) -> std::path::PathBuf {
    let p = dir.join("mini-heap.toml");
    std::fs::write(&p, mini_heap_toml().toml()).unwrap();
    p
}

/// The two tests that run LIGGGHTS take turns. On 2026-12-25 one GNU parallel job failed
/// in CI while the Slurm test's task ran a third LIGGGHTS on the 2 cores (not reproduced in
/// 4 reruns); its log was lost with the temporary directory, so a failure now prints the
/// logs ([`logs_under`]).
static LIGGGHTS_RUNS: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Every `log.txt` under `dir` (the emitted runs' LIGGGHTS output), the last 40 lines of
/// each, for a failure message.
fn logs_under(dir: &Path) -> String {
    let mut out = String::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in entries.flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.file_name().is_some_and(|n| n == "log.txt") {
                let text = std::fs::read_to_string(&p).unwrap_or_default();
                let lines: Vec<&str> = text.lines().collect();
                let tail = lines[lines.len().saturating_sub(40)..].join("\n");
                out.push_str(&format!("--- {}\n{tail}\n", p.display()));
            }
        }
    }
    out
}

fn have(program: &str, test: &str) -> bool {
    require(
        heapseg::output::view::find_program(program).is_some(),
        &format!("`{program}`"),
        test,
    )
}

fn heapseg() -> Command {
    Command::cargo_bin("heapseg").unwrap()
}

#[test]
fn parallel_file_runs_for_real_and_is_imported() {
    if !have("liggghts", "parallel_emit") || !have("parallel", "parallel_emit") {
        return;
    }
    let _turn = LIGGGHTS_RUNS.lock().unwrap_or_else(|e| e.into_inner());
    let tmp = tempfile::tempdir().unwrap();
    let scene = scene_file(tmp.path());
    let out = tmp.path().join("cluster");
    heapseg()
        .args(["reference", "regenerate"])
        .arg(&scene)
        .args([
            "--engines",
            "liggghts",
            "--seeds",
            "2",
            "--emit",
            "parallel",
        ])
        .arg(&out)
        .assert()
        .success()
        .stdout(predicate::str::contains("2 runs"));
    let jobs = std::fs::read_to_string(out.join("jobs.txt")).unwrap();
    assert_eq!(jobs.lines().count(), 2, "{jobs}");
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["runs"].as_array().unwrap().len(), 2);
    // Run the command file with GNU parallel, as a user would.
    let st = std::process::Command::new("parallel")
        .args(["--will-cite", "--halt", "now,fail=1", "--jobs", "2"])
        .stdin(std::fs::File::open(out.join("jobs.txt")).unwrap())
        .status()
        .unwrap();
    assert!(st.success(), "parallel failed: {st}\n{}", logs_under(&out));
    // Each run directory now holds exactly its final dump; import gathers them.
    let reference = tmp.path().join("reference");
    let dirs: Vec<String> = manifest["runs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["dir"].as_str().unwrap().to_string())
        .collect();
    heapseg()
        .args(["reference", "import"])
        .arg(&scene)
        .args(["--engine", "liggghts", "--reference"])
        .arg(&reference)
        .args(&dirs)
        .assert()
        .success();
    let stored: Vec<_> = walk(&reference);
    assert!(
        stored.iter().any(|p| p.ends_with("PROVENANCE")),
        "no provenance in {stored:?}"
    );
    let prov = std::fs::read_to_string(stored.iter().find(|p| p.ends_with("PROVENANCE")).unwrap())
        .unwrap();
    assert!(
        prov.contains("LIGGGHTS"),
        "engine version from the logs:\n{prov}"
    );
}

fn walk(d: &Path) -> Vec<std::path::PathBuf> {
    let mut v = Vec::new();
    if let Ok(rd) = std::fs::read_dir(d) {
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                v.extend(walk(&p));
            } else {
                v.push(p);
            }
        }
    }
    v
}

#[test]
fn slurm_script_is_valid_and_its_body_runs_one_task() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = scene_file(tmp.path());
    let out = tmp.path().join("slurm");
    heapseg()
        .args(["reference", "regenerate"])
        .arg(&scene)
        .args(["--engines", "liggghts", "--seeds", "3", "--emit", "slurm"])
        .arg(&out)
        .assert()
        .success();
    let script = out.join("job.sbatch");
    let text = std::fs::read_to_string(&script).unwrap();
    assert!(text.contains("#SBATCH --array=0-2"), "{text}");
    assert!(text.contains("#SBATCH --time="), "{text}");
    let st = std::process::Command::new("bash")
        .arg("-n")
        .arg(&script)
        .status()
        .unwrap();
    assert!(st.success(), "bash -n: {text}");
    // Without an array task id the script refuses to guess.
    let st = std::process::Command::new("bash")
        .arg(&script)
        .env_remove("SLURM_ARRAY_TASK_ID")
        .output()
        .unwrap();
    assert!(!st.status.success());
    if !have("liggghts", "slurm_emit") {
        return;
    }
    // Task 1 runs the second seed's deck (seeds 3, 4, 5), as sbatch would.
    let _turn = LIGGGHTS_RUNS.lock().unwrap_or_else(|e| e.into_inner());
    let st = std::process::Command::new("bash")
        .arg(&script)
        .env("SLURM_ARRAY_TASK_ID", "1")
        .status()
        .unwrap();
    assert!(st.success(), "task 1 failed: {st}\n{}", logs_under(&out));
    let seed2 = out.join("yade-mini-heap/seed-4/post/final.heapseg");
    assert!(seed2.is_file(), "task 1 wrote no final dump");
    assert!(
        !out.join("yade-mini-heap/seed-3/post/final.heapseg")
            .exists()
    );
}

#[test]
fn native_cannot_be_emitted() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = scene_file(tmp.path());
    heapseg()
        .args(["reference", "regenerate"])
        .arg(&scene)
        .args(["--engines", "native", "--emit", "parallel"])
        .arg(tmp.path().join("x"))
        .assert()
        .code(2)
        .stderr(predicate::str::contains("native engine has no input deck"));
    heapseg()
        .args(["reference", "regenerate"])
        .arg(&scene)
        .args(["--engines", "liggghts", "--emit", "pbs"])
        .arg(tmp.path().join("y"))
        .assert()
        .code(2)
        .stderr(predicate::str::contains("must be slurm or parallel"));
}

#[test]
fn emitted_seed_count_defaults_to_what_each_engine_stores() {
    // No --seeds: LIGGGHTS references hold 20 seeds, YADE ones 5 (a YADE run costs
    // 10–20× a LIGGGHTS one here); --seeds applies to both.
    let tmp = tempfile::tempdir().unwrap();
    let scene = scene_file(tmp.path());
    let out = tmp.path().join("both");
    heapseg()
        .args(["reference", "regenerate"])
        .arg(&scene)
        .args(["--engines", "liggghts,yade", "--emit", "parallel"])
        .arg(&out)
        .assert()
        .success()
        .stdout(predicate::str::contains("liggghts: 20 runs"))
        .stdout(predicate::str::contains("yade: 5 runs"));
    assert_eq!(
        (lines_in(&out, "liggghts"), lines_in(&out, "yade")),
        (20, 5)
    );
    let out = tmp.path().join("three");
    heapseg()
        .args(["reference", "regenerate"])
        .arg(&scene)
        .args([
            "--engines",
            "liggghts,yade",
            "--seeds",
            "3",
            "--emit",
            "parallel",
        ])
        .arg(&out)
        .assert()
        .success();
    assert_eq!((lines_in(&out, "liggghts"), lines_in(&out, "yade")), (3, 3));
    heapseg()
        .args(["reference", "regenerate"])
        .arg(&scene)
        .args(["--seeds", "0", "--emit", "parallel"])
        .arg(tmp.path().join("zero"))
        .assert()
        .code(2)
        .stderr(predicate::str::contains("--seeds must be at least 1"));
}

fn lines_in(dir: &Path, engine: &str) -> usize {
    std::fs::read_to_string(dir.join(engine).join("jobs.txt"))
        .unwrap()
        .lines()
        .count()
}
