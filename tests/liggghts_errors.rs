//! Error paths of the LIGGGHTS runner and the shared external-program helper: a missing
//! binary, a program that reports an error, one that crashes, one that hangs past its
//! timeout. These use small shell scripts standing in for `liggghts` (plumbing only; no
//! claim about LIGGGHTS' physics comes from them), run through the real `heapseg` CLI
//! with `HEAPSEG_LIGGGHTS` pointing at the script.

mod common;

use heapseg::engines::external::External;
use heapseg::error::Error;
use std::path::Path;
use std::time::Duration;

fn script(dir: &Path, name: &str, body: &str) -> std::path::PathBuf {
    use std::os::unix::fs::PermissionsExt;
    let p = dir.join(name);
    std::fs::write(&p, format!("#!/bin/sh\n{body}\n")).unwrap();
    std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
    p
}

/// `heapseg run repose-slot-ci --engine liggghts` with `fake` standing in for LIGGGHTS.
fn heapseg_cmd(fake: &Path, out: &Path) -> std::process::Command {
    let mut c = std::process::Command::new(assert_cmd::cargo::cargo_bin("heapseg"));
    c.args([
        "run",
        "repose-slot-ci",
        "--engine",
        "liggghts",
        "--no-vtk",
        "--out",
    ])
    .arg(out)
    .env("HEAPSEG_LIGGGHTS", fake)
    .stdin(std::process::Stdio::null());
    c
}

fn heapseg_run(fake: &Path, out: &Path) -> assert_cmd::assert::Assert {
    let mut c = heapseg_cmd(fake, out);
    c.env("HEAPSEG_LIGGGHTS_TIMEOUT", "20");
    assert_cmd::Command::from_std(c).assert()
}

fn stderr_of(a: &assert_cmd::assert::Assert) -> String {
    String::from_utf8_lossy(&a.get_output().stderr).into_owned()
}

#[test]
fn missing_binary_says_how_to_install() {
    let tmp = tempfile::tempdir().unwrap();
    let a = heapseg_run(
        &tmp.path().join("no-such-liggghts"),
        &tmp.path().join("out"),
    )
    .failure();
    let err = stderr_of(&a);
    assert!(
        err.contains("not found (is it installed and on PATH?)"),
        "{err}"
    );
    assert!(err.contains("apt-get install liggghts"), "{err}");
    // the deck was still written, so the user can run it by hand
    assert!(tmp.path().join("out/liggghts/in.heapseg").exists());
}

#[test]
fn liggghts_error_shows_the_log_tail() {
    let tmp = tempfile::tempdir().unwrap();
    let fake = script(
        tmp.path(),
        "liggghts",
        "echo 'LIGGGHTS (Version LIGGGHTS-PUBLIC 3.8.0, fake)'\necho 'ERROR: Illegal fix wall/gran command (./src/fix_wall_gran.cpp:123)'\nexit 1",
    );
    let a = heapseg_run(&fake, &tmp.path().join("out")).failure();
    let err = stderr_of(&a);
    assert!(err.contains("exited with status 1"), "{err}");
    assert!(err.contains("--- last lines of its log ---"), "{err}");
    assert!(
        err.contains("ERROR: Illegal fix wall/gran command"),
        "{err}"
    );
    let log = std::fs::read_to_string(tmp.path().join("out/liggghts/output.log")).unwrap();
    assert!(log.contains("ERROR: Illegal fix wall/gran"));
}

#[test]
fn error_with_exit_status_zero_is_still_an_error() {
    let tmp = tempfile::tempdir().unwrap();
    let fake = script(
        tmp.path(),
        "liggghts",
        "echo 'ERROR: Lost atoms: original 10 current 9 (./src/thermo.cpp:400)'\nexit 0",
    );
    let err = stderr_of(&heapseg_run(&fake, &tmp.path().join("out")).failure());
    assert!(err.contains("reported `ERROR: Lost atoms"), "{err}");
}

#[test]
fn crash_is_reported_as_a_signal() {
    let tmp = tempfile::tempdir().unwrap();
    let fake = script(tmp.path(), "liggghts", "echo 'step 1'\nkill -SEGV $$");
    let err = stderr_of(&heapseg_run(&fake, &tmp.path().join("out")).failure());
    assert!(err.contains("crashed (killed by signal 11)"), "{err}");
    assert!(err.contains("step 1"), "{err}");
}

#[test]
fn no_final_dump_is_reported() {
    let tmp = tempfile::tempdir().unwrap();
    let fake = script(tmp.path(), "liggghts", "echo 'all fine, honestly'");
    let err = stderr_of(&heapseg_run(&fake, &tmp.path().join("out")).failure());
    assert!(err.contains("ended without writing"), "{err}");
    assert!(err.contains("post/final.heapseg"), "{err}");
}

#[test]
fn helper_times_out_and_streams_lines() {
    let tmp = tempfile::tempdir().unwrap();
    let fake = script(
        tmp.path(),
        "slow",
        "echo one\necho two >&2\nsleep 30\necho never",
    );
    let mut ext = External::new(
        fake.display().to_string(),
        tmp.path(),
        tmp.path().join("slow.log"),
    );
    ext.timeout = Some(Duration::from_millis(500));
    let mut seen = Vec::new();
    let t0 = std::time::Instant::now();
    let r = ext.run(&mut |l| seen.push(l.to_string()));
    assert!(t0.elapsed() < Duration::from_secs(15), "{:?}", t0.elapsed());
    match r {
        Err(Error::External {
            message, log_tail, ..
        }) => {
            assert!(message.contains("killed after the timeout"), "{message}");
            assert!(
                log_tail.contains("one") && log_tail.contains("two"),
                "{log_tail}"
            );
        }
        other => panic!("{other:?}"),
    }
    seen.sort();
    assert_eq!(seen, ["one", "two"]);
    let log = std::fs::read_to_string(tmp.path().join("slow.log")).unwrap();
    assert!(log.contains("one") && log.contains("two"));
}

#[test]
fn helper_succeeds_and_returns_output() {
    let tmp = tempfile::tempdir().unwrap();
    let fake = script(tmp.path(), "ok", "echo hello\necho world");
    let ext = External::new(
        fake.display().to_string(),
        tmp.path(),
        tmp.path().join("ok.log"),
    );
    let f = ext.run(&mut |_| {}).unwrap();
    assert_eq!(f.output, "hello\nworld\n");
}

#[test]
fn sigterm_terminates_the_external_code_and_exits_130() {
    let tmp = tempfile::tempdir().unwrap();
    let pid_file = tmp.path().join("pid");
    // the version probe (`-h`) answers at once; the run itself waits
    let fake = script(
        tmp.path(),
        "liggghts",
        &format!(
            "case \"$1\" in\n  -in) echo $$ > {}; exec sleep 60;;\n  *) echo 'LIGGGHTS (Version LIGGGHTS-PUBLIC 3.8.0, fake)';;\nesac",
            pid_file.display()
        ),
    );
    let child = heapseg_cmd(&fake, &tmp.path().join("out"))
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = std::time::Instant::now();
    let pid = loop {
        if let Ok(s) = std::fs::read_to_string(&pid_file)
            && !s.trim().is_empty()
        {
            break s.trim().to_string();
        }
        assert!(t0.elapsed() < Duration::from_secs(60), "the fake never ran");
        std::thread::sleep(Duration::from_millis(20));
    };
    let (code, err) = common::signal_and_wait(child, "TERM");
    assert_eq!(code, Some(130), "{err}");
    assert!(err.contains("stopped by SIGTERM"), "{err}");
    assert!(err.contains("starts again from the beginning"), "{err}");
    // the program was terminated, not left running (it would sleep for a minute)
    let alive = std::process::Command::new("kill")
        .args(["-0", &pid])
        .stderr(std::process::Stdio::null())
        .status()
        .unwrap();
    assert!(!alive.success(), "the fake LIGGGHTS (pid {pid}) still runs");
}

/// Every LIGGGHTS run gets an Open MPI session directory of its own
/// (`OMPI_MCA_orte_tmpdir_base`), which exists while it runs and is gone after it, so
/// two runs at once never share `/tmp/ompi.<host>.<uid>` (the race that killed a run of
/// `verify --jobs 2`; see `engines::liggghts::run`). The stand-in records the variable
/// and whether the directory is there, then fails (no dump), which is enough: the
/// directory is made before the program starts and removed on every way out.
#[test]
fn each_run_has_its_own_mpi_session_directory() {
    let tmp = tempfile::tempdir().unwrap();
    let seen = tmp.path().join("seen");
    let fake = script(
        tmp.path(),
        "liggghts",
        &format!(
            "d=\"$OMPI_MCA_orte_tmpdir_base\"\n[ -n \"$d\" ] && [ -d \"$d\" ] && echo \"$d\" >> {}\nexit 1",
            seen.display()
        ),
    );
    for k in 0..2 {
        heapseg_run(&fake, &tmp.path().join(format!("out{k}"))).failure();
    }
    let dirs: Vec<String> = std::fs::read_to_string(&seen)
        .expect("the stand-in saw no session directory")
        .lines()
        .map(String::from)
        .collect();
    assert_eq!(dirs.len(), 2, "{dirs:?}");
    assert_ne!(dirs[0], dirs[1], "two runs shared a session directory");
    for d in &dirs {
        assert!(d.contains("hs-ompi-"), "{d}");
        assert!(!Path::new(d).exists(), "{d} was left behind");
    }
}
