//! The YADE runner: two runs at once keep their service sockets on loopback and apart,
//! a failing script is a clear error with the log tail, a missing binary says how to
//! install it, and the CLI (`heapseg run --engine yade`, `heapseg export yade`) writes the
//! same outputs as the other engines.
//!
//! Live parts skip (printing why) only when `yade` is absent and `CI` is unset.

mod common;

use assert_cmd::Command;
use heapseg::engines::RunOptions;
use heapseg::engines::yade::{self, ScriptOptions, script};
use heapseg::error::Error;
use heapseg::scene::{Scene, load_str};

fn yade_or_skip(test: &str) -> bool {
    common::require(yade::available(), "`yade`", test)
}

const DROP: &str = r#"
name = "yade-runner-drop"
dimension = 3
gravity = [0.0, 0.0, -9.81]
[domain]
min = [-0.01, -0.01, -0.001]
max = [0.01, 0.01, 0.02]
[[materials]]
name = "glass"
density = 2500.0
youngs_modulus = 1e7
poisson_ratio = 0.25
[[pairs]]
materials = ["glass", "glass"]
restitution = 0.5
friction = 0.3
[[species]]
name = "s"
diameter = 0.002
material = "glass"
[[walls]]
kind = "plane"
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
material = "glass"
[[particles]]
species = "s"
position = [0.0, 0.0, 0.0012]
velocity = [0.1, 0.0, -0.3]
[run]
time_step_fraction = 0.1
duration = 0.002
output_interval = 0.001
"#;

fn drop_scene() -> Scene {
    load_str(DROP, "drop", &[]).unwrap()
}

#[test]
fn two_simultaneous_runs_use_distinct_loopback_ports() {
    if !yade_or_skip("two_runs") {
        return;
    }
    let scene = drop_scene();
    let dirs: Vec<_> = (0..2)
        .map(|_| {
            tempfile::Builder::new()
                .prefix("yade-par-")
                .tempdir()
                .unwrap()
        })
        .collect();
    let results: Vec<_> = std::thread::scope(|s| {
        let hs: Vec<_> = dirs
            .iter()
            .map(|d| {
                let scene = &scene;
                s.spawn(move || {
                    let mut o = RunOptions::new(d.path());
                    o.vtk = false;
                    yade::run(scene, &o)
                })
            })
            .collect();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let mut ports = Vec::new();
    for (r, d) in results.into_iter().zip(&dirs) {
        let r = r.unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(r.final_frame.len(), 1);
        let log = std::fs::read_to_string(d.path().join("yade/output.log")).unwrap();
        let addrs = yade::bound_addresses(&log);
        eprintln!("service sockets: {addrs:?}");
        assert_eq!(addrs.len(), 2, "telnet prompt and XMLRPC server: {log}");
        for a in addrs {
            let (host, port) = a.rsplit_once(':').unwrap();
            assert_eq!(host, "127.0.0.1", "{a}");
            ports.push(port.parse::<u16>().unwrap());
        }
        let sockets = r.metrics.extra.get("service_sockets").unwrap();
        assert_eq!(sockets.as_array().unwrap().len(), 2);
    }
    let mut uniq = ports.clone();
    uniq.sort();
    uniq.dedup();
    assert_eq!(uniq.len(), ports.len(), "ports collided: {ports:?}");
}

#[test]
fn failing_script_is_an_external_error_with_the_log_tail() {
    if !yade_or_skip("failing_script") {
        return;
    }
    let scene = load_any_ci();
    let s = yade::generate(&scene, &ScriptOptions::default()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let work = dir.path().join("yade");
    yade::run::prepare(&s, &work).unwrap();
    // a truncated feed schedule: the script must refuse it
    let feed = work.join(script::FEED_FILE);
    let text = std::fs::read_to_string(&feed).unwrap();
    let short: String = text.lines().take(5).map(|l| format!("{l}\n")).collect();
    std::fs::write(&feed, short).unwrap();
    let err = yade::command(&work, None).run(&mut |_| {}).unwrap_err();
    match &err {
        Error::External {
            program,
            message,
            log_tail,
        } => {
            assert_eq!(program, "yade");
            assert!(message.contains("exited with status"), "{message}");
            assert!(log_tail.contains("holds 4 insertions"), "{log_tail}");
        }
        other => panic!("expected an external error, got {other:?}"),
    }
    eprintln!("{err}");
}

fn load_any_ci() -> Scene {
    heapseg::scene::load_any("repose-slot-ci", &[]).unwrap()
}

#[test]
fn missing_binary_says_how_to_install() {
    let dir = tempfile::tempdir().unwrap();
    let mut cmd = yade::command(dir.path(), None);
    cmd.program = "/nonexistent/heapseg-test/yade".into();
    let err = cmd.run(&mut |_| {}).unwrap_err();
    let text = err.to_string();
    assert!(text.contains("not found"), "{text}");
    assert!(text.contains("apt-get install yade"), "{text}");
}

#[test]
fn cli_run_and_export() {
    let dir = tempfile::tempdir().unwrap();
    // export needs no YADE
    Command::cargo_bin("heapseg")
        .unwrap()
        .args(["export", "yade", "repose-slot-ci", "--out"])
        .arg(dir.path().join("exp"))
        .assert()
        .success();
    assert!(dir.path().join("exp/heapseg.py").exists());
    assert!(dir.path().join("exp/feed.txt").exists());
    if !yade_or_skip("cli_run") {
        return;
    }
    let scene_file = dir.path().join("drop.toml");
    std::fs::write(&scene_file, DROP).unwrap();
    let out = dir.path().join("run");
    Command::cargo_bin("heapseg")
        .unwrap()
        .args(["run"])
        .arg(&scene_file)
        .args(["--engine", "yade", "--threads", "1", "--out"])
        .arg(&out)
        .assert()
        .success()
        .stdout(predicates::str::contains("yade on 2023"));
    let f = heapseg::frame::Frame::read_csv(out.join("final.csv")).unwrap();
    assert_eq!(f.len(), 1);
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(m["engine"], "yade");
    assert!(m["engine_version"].as_str().unwrap().starts_with("2023"));
    assert!(m["wall_time_s"].as_f64().unwrap() > 0.0);
    assert!(m["steps"].as_u64().unwrap() > 0);
    assert!((m["sim_time_s"].as_f64().unwrap() - 0.002).abs() < 1e-4);
    // frames of the output interval, as CSV and VTK like the other engines
    assert!(out.join("frames/frame_00001.csv").exists());
    assert!(out.join("frames/frame_00002.csv").exists());
    assert!(out.join("frames.pvd").exists());
    assert!(out.join("walls.vtp").exists());
}

#[test]
fn vtk_recorder_writes_files_when_asked() {
    if !yade_or_skip("vtk_recorder") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let mut o = RunOptions::new(dir.path());
    o.vtk = false;
    let sopts = ScriptOptions {
        vtk: true,
        ..Default::default()
    };
    yade::run_with(&drop_scene(), &o, &sopts).unwrap_or_else(|e| panic!("{e}"));
    let n = std::fs::read_dir(dir.path().join("yade/vtk"))
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().ends_with(".vtu"))
        .count();
    assert!(n >= 2, "{n} VTK files");
}
