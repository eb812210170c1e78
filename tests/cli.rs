//! The command line: exit codes (0 ok, 2 bad input, 1 failure), messages with their
//! cause, `scene check` of every reference scene, `scene show` printing a scene that
//! checks again, and `--help` on every subcommand.

use assert_cmd::Command;
use predicates::prelude::*;

fn heapseg() -> Command {
    Command::cargo_bin("heapseg").unwrap()
}

#[test]
fn scene_check_accepts_all_reference_scenes() {
    let files: Vec<String> = std::fs::read_dir("reference/scenes")
        .unwrap()
        .map(|e| e.unwrap().path().display().to_string())
        .filter(|p| p.ends_with(".toml"))
        .collect();
    assert!(files.len() >= 10, "{files:?}");
    heapseg()
        .args(["scene", "check"])
        .args(&files)
        .assert()
        .success()
        .stdout(predicate::str::contains("ok").count(files.len()));
}

#[test]
fn bad_scene_exits_2_with_the_key_named() {
    let dir = tempfile::tempdir().unwrap();
    let text = heapseg::scene::preset("segregation-slot-case2-ci")
        .unwrap()
        .replace("mixing_ratio = 0.1", "mixing_ratio = 1.2");
    let path = dir.path().join("bad.toml");
    std::fs::write(&path, text).unwrap();
    heapseg()
        .args(["scene", "check"])
        .arg(&path)
        .assert()
        .code(2)
        .stderr(predicate::str::contains(
            "feed.mixing_ratio = 1.2: must be in (0, 1)",
        ))
        .stderr(predicate::str::contains("bad.toml"));
}

#[test]
fn missing_file_and_unknown_preset_exit_2() {
    heapseg()
        .args(["scene", "check", "no-such-scene"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("not a built-in scene"))
        .stderr(predicate::str::contains("repose-slot"));
}

#[test]
fn scene_show_prints_a_scene_that_checks_again() {
    let out = heapseg()
        .args([
            "scene",
            "show",
            "repose-slot-ci",
            "--set",
            "pairs.glass/glass.rolling_friction=0.4",
        ])
        .assert()
        .success()
        .get_output()
        .stdout
        .clone();
    let text = String::from_utf8(out).unwrap();
    let s = heapseg::scene::load_str(&text, "shown", &[]).unwrap();
    assert_eq!(s.pair("glass", "glass").unwrap().rolling_friction, 0.4);
}

/// `heapseg scene show X | head -1`: a reader that closed the pipe ends the command
/// quietly (SIGPIPE, as for other tools), not with a panic "failed printing to stdout".
#[cfg(unix)]
#[test]
fn a_closed_stdout_pipe_ends_the_command_without_a_panic() {
    use std::os::unix::process::ExitStatusExt;
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader); // closed before the command writes a byte
    let bin = assert_cmd::cargo::cargo_bin("heapseg");
    let out = std::process::Command::new(bin)
        .args(["scene", "show", "segregation-slot-case1"])
        .stdout(writer)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap()
        .wait_with_output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "stderr: {err}");
    assert_eq!(
        out.status.signal(),
        Some(libc::SIGPIPE),
        "status {:?}",
        out.status
    );
}

#[test]
fn scene_show_preset_keeps_its_comments() {
    heapseg()
        .args(["scene", "show", "repose-slot"])
        .assert()
        .success()
        .stdout(predicate::str::starts_with("# repose-slot"));
}

#[test]
fn bad_override_exits_2() {
    heapseg()
        .args(["scene", "check", "repose-slot-ci", "--set", "run.seed"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("expected KEY=VALUE"));
}

#[test]
fn help_on_every_subcommand() {
    heapseg().arg("--help").assert().success();
    for sub in [
        &["scene"][..],
        &["scene", "check"],
        &["scene", "show"],
        &["run"],
        &["compare"],
        &["slm"],
    ] {
        heapseg()
            .args(sub)
            .arg("--help")
            .assert()
            .success()
            .stdout(predicate::str::contains("Usage"));
    }
}

/// One scene means the same on every engine: a time step above the critical one (0.4 of
/// the Rayleigh time is above this scene's Hertz limit, 0.31) is refused with the same
/// message by `scene check`, `run` on each engine and both exporters — and accepted by
/// all of them with `run.force_time_step`.
#[test]
fn a_step_above_critical_is_refused_everywhere_with_one_message() {
    let dir = tempfile::tempdir().unwrap();
    let set = ["--set", "run.time_step_fraction=0.4"];
    let out = dir.path().join("o");
    let out = out.to_str().unwrap();
    let commands: Vec<Vec<&str>> = vec![
        vec!["scene", "check", "repose-slot-ci"],
        vec!["export", "liggghts", "repose-slot-ci", "--out", out],
        vec!["export", "yade", "repose-slot-ci", "--out", out],
        vec!["run", "repose-slot-ci", "--engine", "native", "--out", out],
        vec![
            "run",
            "repose-slot-ci",
            "--engine",
            "liggghts",
            "--out",
            out,
        ],
        vec!["run", "repose-slot-ci", "--engine", "yade", "--out", out],
    ];
    let mut messages = Vec::new();
    for c in &commands {
        let o = heapseg().args(c).args(set).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{c:?}");
        let err = String::from_utf8_lossy(&o.stderr).to_string();
        let line = err
            .lines()
            .find(|l| l.contains("above the critical step"))
            .unwrap_or_else(|| panic!("{c:?}: {err}"))
            .trim_start_matches("error: ")
            .to_string();
        messages.push(line);
    }
    assert!(messages.windows(2).all(|w| w[0] == w[1]), "{messages:#?}");
    assert!(!std::path::Path::new(out).exists(), "nothing written");
    // forced: the check and both exporters accept it
    for c in &commands[..3] {
        heapseg()
            .args(c)
            .args(set)
            .args(["--set", "run.force_time_step=true"])
            .assert()
            .success();
    }
}

/// `heapseg segregation`: a bad case is refused before anything is written; a short
/// case-3 pour writes one CSV row per sampling box with a finite I_s, and both plots.
#[test]
fn segregation_study_writes_its_table_and_plots() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("seg");
    heapseg()
        .args(["segregation", "--cases", "4", "--out"])
        .arg(&out)
        .assert()
        .code(2)
        .stderr(predicate::str::contains("Table 1 has cases 1, 2 and 3"));
    assert!(
        !out.exists(),
        "a refused study must not create its output dir"
    );
    heapseg()
        .args([
            "segregation",
            "--cases",
            "3",
            "--set",
            "run.duration=0.3",
            "--set",
            "feed.stop=0.25",
            "--out",
        ])
        .arg(&out)
        .assert()
        .success()
        .stdout(predicate::str::contains("case 3 (M_i = 0.3): I_s = "));
    let csv = std::fs::read_to_string(out.join("segregation.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(rows.len(), 10, "one row per box of the heap line:\n{csv}");
    for r in rows {
        let is: f64 = r.split(',').nth(3).unwrap().parse().unwrap();
        assert!(is.is_finite() && is >= 0.0, "{r}");
    }
    assert!(out.join("profiles.svg").exists());
    assert!(out.join("segregation_index.svg").exists());
}
