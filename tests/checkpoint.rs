//! Checkpoint and resume of native runs (`heapseg run --resume`, `run.checkpoint_interval`,
//! SIGINT/SIGTERM), and the output-directory and domain-size checks of `heapseg run`.
//!
//! Engineering claim: a native run is a pure function of its scene, and a checkpoint
//! holds its complete state (particles, contact and wall history, the pair list in its
//! summation order, feed position, run bookkeeping), so a run stopped anywhere — cleanly,
//! by a signal, or by SIGKILL at a random moment — and resumed, with any thread count
//! before and after, ends in a `final.csv` (and frames, `.pvd`) byte-identical to the
//! run that was never stopped. CSV frames print every f64 in its shortest round-trip
//! form, so byte-identical files are bit-identical states. A checkpoint from another
//! scene or version, or a damaged one, is refused with exit code 2 and the reason; the
//! decoder never panics.

mod common;
use common::{SceneToml, binary_pour};
use heapseg::dem::checkpoint;
use heapseg::engines::RunOptions;
use heapseg::math::{D2, D3};
use heapseg::scene::load_str;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

/// A 3D binary pour with friction and CDT rolling resistance into the shared fixture's
/// open box (the pour of tests/dem_determinism.rs, shorter): 1500 particles, ~6000 steps.
fn pour3() -> String {
    binary_pour(0.15, 0.2, 0.04).toml().to_string()
}

/// A planar heap (tests/data/tiny-repose.toml in 2D, shorter): a 5 cm half slot in the
/// plane y = 5 mm, glass on a steel floor and symmetry plane, epsd rolling springs (so the
/// checkpoint carries them), a rising feed tank, particles leaving the domain at the open
/// end.
fn heap2() -> String {
    SceneToml::new("heap2d", 2, [0.0; 3], [0.05, 0.01, 0.06])
        .plane_y(0.005)
        .gravity([0.0, 0.0, -9.81])
        .glass(1e7)
        .material("steel", 7900.0, 1e7, 0.28)
        .pair(
            "glass",
            "glass",
            0.5,
            0.5,
            "rolling_friction = 0.2\nrolling_model = \"epsd\"",
        )
        .pair(
            "glass",
            "steel",
            0.5,
            0.5,
            "rolling_friction = 0.5\nrolling_model = \"epsd\"",
        )
        .species("coarse", 0.002, "glass")
        .plane("floor", [0.0; 3], [0.0, 0.0, 1.0], "steel")
        .plane("symmetry", [0.0; 3], [1.0, 0.0, 0.0], "steel")
        .raw(
            r#"
[feed]
region = { min = [0.0012, 0.0012, 0.012], max = [0.0068, 0.0088, 0.016] }
coarse = "coarse"
volume_rate = 3.17e-6
velocity = [0.0, 0.0, -0.5]
start = 0.0
stop = 0.5
tank = { clearance_min = 2.0, clearance_max = 5.0 }
[run]
time_step_fraction = 0.2
duration = 0.6
seed = 1
output_interval = 0.1
"#,
        )
        .toml()
        .to_string()
}

fn bin() -> PathBuf {
    assert_cmd::cargo::cargo_bin("heapseg")
}

/// Scratch space of this test binary.
fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("checkpoint")
        .join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn scene_file(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, text).unwrap();
    p
}

fn run_cmd(scene: &Path, out: &Path, threads: usize, extra: &[&str]) -> Command {
    let mut c = Command::new(bin());
    c.arg("run")
        .arg(scene)
        .arg("--out")
        .arg(out)
        .arg("--threads")
        .arg(threads.to_string())
        .args(extra)
        .stdin(Stdio::null());
    c
}

fn run_ok(scene: &Path, out: &Path, threads: usize, extra: &[&str]) -> Output {
    let o = run_cmd(scene, out, threads, extra).output().unwrap();
    assert!(
        o.status.success(),
        "heapseg run {} --out {} failed ({:?}): {}",
        scene.display(),
        out.display(),
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

/// The uninterrupted run of a scene (1 thread, no checkpoint interval), once per process.
struct Reference {
    scene: PathBuf,
    out: PathBuf,
}

fn reference(which: &'static str) -> &'static Reference {
    static POUR: OnceLock<Reference> = OnceLock::new();
    static LONG: OnceLock<Reference> = OnceLock::new();
    static HEAP: OnceLock<Reference> = OnceLock::new();
    static REL: OnceLock<Reference> = OnceLock::new();
    let (cell, text) = match which {
        "pour" => (&POUR, pour3()),
        // the relative-ω CDT: its cap shares come from the contact counts of the last
        // force pass, which a resume rebuilds from the checkpoint's pair list
        "pour-relative" => (
            &REL,
            pour3().replace(
                "rolling_model = \"cdt\"",
                "rolling_model = \"cdt-relative\"",
            ),
        ),
        // the pour settling longer: time for several kills
        "pour-long" => (&LONG, pour3().replace("duration = 0.2", "duration = 0.3")),
        _ => (&HEAP, heap2()),
    };
    cell.get_or_init(|| {
        let dir = scratch(&format!("reference-{which}"));
        let scene = scene_file(&dir, which, &text);
        let out = dir.join("out");
        run_ok(&scene, &out, 1, &[]);
        Reference { scene, out }
    })
}

fn read(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// `final.csv`, every frame (CSV and VTU) and `frames.pvd` of `b` are byte-identical to
/// those of `a`.
fn assert_same_outputs(a: &Path, b: &Path) {
    assert!(
        read(&a.join("final.csv")) == read(&b.join("final.csv")),
        "final.csv of {} differs from {}",
        b.display(),
        a.display()
    );
    let names = |d: &Path| {
        let mut v: Vec<String> = std::fs::read_dir(d.join("frames"))
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    };
    assert_eq!(names(a), names(b), "frame files");
    for n in names(a) {
        let (fa, fb) = (a.join("frames").join(&n), b.join("frames").join(&n));
        assert!(read(&fa) == read(&fb), "{} differs", fb.display());
    }
    let pvd = a.join("frames.pvd");
    if pvd.exists() {
        assert!(
            read(&pvd) == read(&b.join("frames.pvd")),
            "frames.pvd differs"
        );
    }
    let ka: serde_json::Value = serde_json::from_slice(&read(&a.join("metrics.json"))).unwrap();
    let kb: serde_json::Value = serde_json::from_slice(&read(&b.join("metrics.json"))).unwrap();
    assert_eq!(
        ka["kinetic_energy"], kb["kinetic_energy"],
        "kinetic-energy samples"
    );
    assert_eq!(ka["steps"], kb["steps"]);
}

/// No temporary file (`.NAME.tmp-PID`) left in `dir` or `dir/frames`.
fn assert_no_temp_files(dir: &Path) {
    for d in [dir.to_path_buf(), dir.join("frames")] {
        for e in std::fs::read_dir(&d).unwrap() {
            let n = e.unwrap().file_name().to_string_lossy().into_owned();
            assert!(
                !n.contains(".tmp-"),
                "temporary file {n} left in {}",
                d.display()
            );
        }
    }
}

/// Copy a finished run directory, keeping only what existed when its last checkpoint was
/// written (frames up to that time, the checkpoint), as a run killed right after it.
fn cut_back_to_checkpoint(from: &Path, to: &Path) -> f64 {
    std::fs::create_dir_all(to.join("frames")).unwrap();
    let ck = checkpoint::path_in(from);
    let info = checkpoint::info(&ck).unwrap();
    std::fs::copy(&ck, checkpoint::path_in(to)).unwrap();
    for e in std::fs::read_dir(from.join("frames")).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "csv") {
            let f = heapseg::frame::Frame::read_csv(&p).unwrap();
            if f.time <= info.time {
                std::fs::copy(&p, to.join("frames").join(p.file_name().unwrap())).unwrap();
                let vtu = p.with_extension("vtu");
                if vtu.exists() {
                    std::fs::copy(&vtu, to.join("frames").join(vtu.file_name().unwrap())).unwrap();
                }
            }
        }
    }
    info.time
}

/// Uninterrupted with checkpoints (threads `t1`) = uninterrupted without; resumed from
/// its last mid-run checkpoint with threads `t2` = uninterrupted, every output file.
fn resume_matches(which: &'static str, interval: &str, t1: usize, t2: usize) {
    let r = reference(which);
    let dir = scratch(&format!("resume-{which}-{t1}-{t2}"));
    let b = dir.join("with-checkpoints");
    let set = format!("run.checkpoint_interval={interval}");
    run_ok(&r.scene, &b, t1, &["--set", &set]);
    assert_same_outputs(&r.out, &b);
    let c = dir.join("resumed");
    let t = cut_back_to_checkpoint(&b, &c);
    let duration = load_str(&std::fs::read_to_string(&r.scene).unwrap(), "s", &[])
        .unwrap()
        .run
        .duration;
    assert!(t > 0.0 && t < 0.9 * duration, "checkpoint at t = {t}");
    let o = run_ok(&r.scene, &c, t2, &["--set", &set, "--resume"]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("resumed from t = "), "{stdout}");
    assert_same_outputs(&r.out, &c);
    assert_no_temp_files(&c);
}

#[test]
fn resume_3d_pour_two_threads_then_one_is_byte_identical() {
    resume_matches("pour", "0.07", 2, 1);
}

#[test]
fn resume_3d_pour_with_relative_cdt_one_thread_then_two_is_byte_identical() {
    let text = reference("pour-relative").scene.clone();
    assert!(
        std::fs::read_to_string(text)
            .unwrap()
            .contains("cdt-relative")
    );
    resume_matches("pour-relative", "0.07", 1, 2);
}

#[test]
fn resume_2d_heap_one_thread_then_two_is_byte_identical() {
    resume_matches("heap", "0.25", 1, 2);
}

/// A tiny pseudo-random generator (the test prints its seed).
struct Lcg(u64);
impl Lcg {
    fn below(&mut self, n: u64) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 33) % n
    }
}

fn wait_for(p: &Path, limit: Duration) {
    let t0 = Instant::now();
    while !p.exists() {
        assert!(t0.elapsed() < limit, "{} did not appear", p.display());
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[test]
fn sigkill_at_random_points_then_resume_is_byte_identical() {
    let r = reference("pour-long");
    let dir = scratch("sigkill");
    let out = dir.join("out");
    let seed = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_nanos() as u64;
    println!("kill delays from seed {seed}");
    let mut rng = Lcg(seed);
    let set = ["--set", "run.checkpoint_interval=0.01"];
    let mut kills = 0;
    let mut times = Vec::new();
    for round in 0..4 {
        let threads = 1 + round % 2;
        let mut args = set.to_vec();
        if round > 0 {
            args.push("--resume");
        }
        let mut child = run_cmd(&r.scene, &out, threads, &args)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        wait_for(&checkpoint::path_in(&out), Duration::from_secs(60));
        let delay = Duration::from_millis(20 + rng.below(300));
        std::thread::sleep(delay);
        if child.try_wait().unwrap().is_some() {
            break; // finished before the kill
        }
        child.kill().unwrap(); // SIGKILL
        let status = child.wait().unwrap();
        assert!(!status.success());
        kills += 1;
        times.push(checkpoint::info(&checkpoint::path_in(&out)).unwrap().time);
    }
    println!("killed {kills} times; checkpoints then at t = {times:?}");
    assert!(
        kills >= 3,
        "only {kills} kills landed before the run finished"
    );
    run_ok(&r.scene, &out, 2, &[set[0], set[1], "--resume"]);
    assert_same_outputs(&r.out, &out);
    assert_no_temp_files(&out);
}

#[test]
fn sigint_and_sigterm_write_a_checkpoint_and_exit_130() {
    let r = reference("pour");
    let dir = scratch("signals");
    let out = dir.join("out");
    let set = ["--set", "run.checkpoint_interval=0.05"];
    for (round, sig) in ["INT", "TERM"].iter().enumerate() {
        let mut args = set.to_vec();
        if round > 0 {
            args.push("--resume");
        }
        let ck = checkpoint::path_in(&out);
        let before = checkpoint::info(&ck).map_or(0.0, |i| i.time);
        let child = run_cmd(&r.scene, &out, 2 - round, &args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // Signal once the run has written a checkpoint of its own (every 0.05 s of the
        // 0.2 s pour), not after a fixed wall time: how far a run gets in a given time
        // follows the engine's speed and the host's load.
        let t0 = Instant::now();
        while !checkpoint::info(&ck).is_ok_and(|i| i.time > before) {
            assert!(
                t0.elapsed() < Duration::from_secs(60),
                "round {round}: no new checkpoint"
            );
            std::thread::sleep(Duration::from_millis(2));
        }
        let (code, err) = common::signal_and_wait(child, sig);
        assert_eq!(code, Some(130), "SIG{sig}: {err}");
        assert!(err.contains(&format!("interrupted by SIG{sig}")), "{err}");
        assert!(err.contains("--resume"), "{err}");
        let info = checkpoint::info(&ck).unwrap();
        let state = heapseg::frame::Frame::read_csv(out.join("interrupted.csv")).unwrap();
        assert_eq!(
            state.time, info.time,
            "the checkpoint is at the interruption"
        );
        assert!(info.time > 0.0 && info.time < 0.2);
        assert!(!out.join("final.csv").exists());
        assert_no_temp_files(&out);
    }
    run_ok(&r.scene, &out, 1, &[set[0], set[1], "--resume"]);
    assert_same_outputs(&r.out, &out);
    assert!(
        !out.join("interrupted.csv").exists(),
        "superseded by final.csv"
    );
}

/// `calibrate repose` on the tiny heap, 2 seeds one at a time, into `out`.
fn calibrate_cmd(out: &Path) -> Command {
    let mut c = Command::new(bin());
    c.args(["calibrate", "repose", "--scene"])
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/tiny-repose.toml"))
        .args([
            "--mu-r",
            "0.3",
            "--seeds",
            "2",
            "--jobs",
            "1",
            "--threads",
            "1",
        ])
        .arg("--out")
        .arg(out)
        .stdin(Stdio::null());
    c
}

#[test]
fn sigterm_stops_an_ensemble_and_the_same_command_finishes_it_identically() {
    let dir = scratch("ensemble-signal");
    let whole = dir.join("whole");
    let o = calibrate_cmd(&whole).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let cut = dir.join("cut");
    let child = calibrate_cmd(&cut)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // the first run (about 6 s here) is under way once its frames directory exists
    let seed1 = cut.join("mu_r-0.3").join("seed-1");
    wait_for(&seed1.join("frames"), Duration::from_secs(120));
    std::thread::sleep(Duration::from_millis(500));
    let (code, err) = common::signal_and_wait(child, "TERM");
    assert_eq!(code, Some(130), "{err}");
    assert!(err.contains("stopped by SIGTERM"), "{err}");
    assert!(err.contains("0 of 2 runs finished"), "{err}");
    assert!(err.contains("run the same command again"), "{err}");
    // the run in progress stopped with a checkpoint; the next one never started
    assert!(seed1.join(checkpoint::FILE_NAME).exists());
    assert!(!seed1.join("final.csv").exists());
    assert!(
        !cut.join("mu_r-0.3")
            .join("seed-2")
            .join("final.csv")
            .exists()
    );
    assert_no_temp_files(&seed1);
    let o = calibrate_cmd(&cut).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for s in ["seed-1", "seed-2"] {
        let f = |d: &Path| read(&d.join("mu_r-0.3").join(s).join("final.csv"));
        assert!(
            f(&whole) == f(&cut),
            "{s}: final.csv differs after the stop"
        );
    }
}

/// A finished HEAP2 run with checkpoints, once per process.
fn heap_with_checkpoint() -> &'static Path {
    static D: OnceLock<PathBuf> = OnceLock::new();
    D.get_or_init(|| {
        let r = reference("heap");
        let out = scratch("heap-ckpt").join("out");
        run_ok(
            &r.scene,
            &out,
            2,
            &["--set", "run.checkpoint_interval=0.25"],
        );
        out
    })
}

fn resume_fails(scene: &Path, out: &Path, extra: &[&str]) -> String {
    let mut args = vec!["--resume"];
    args.extend_from_slice(extra);
    let o = run_cmd(scene, out, 1, &args).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(
        err.contains(&checkpoint::path_in(out).display().to_string()),
        "names the file: {err}"
    );
    assert!(err.contains("cannot resume from this checkpoint"), "{err}");
    err
}

#[test]
fn checkpoint_of_another_scene_or_version_is_refused() {
    let src = heap_with_checkpoint();
    let good = read(&checkpoint::path_in(src));
    let dir = scratch("other-scene");
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    let ck = checkpoint::path_in(&out);
    std::fs::write(&ck, &good).unwrap();
    // Another seed: another scene.
    let heap = &reference("heap").scene;
    let err = resume_fails(heap, &out, &["--set", "run.seed=2"]);
    assert!(err.contains("written for another scene"), "{err}");
    // Another scene altogether.
    let pour = &reference("pour").scene;
    let err = resume_fails(pour, &out, &[]);
    assert!(err.contains("written for another scene"), "{err}");
    // Another format version.
    let mut b = good.clone();
    b[8] = 99;
    std::fs::write(&ck, &b).unwrap();
    let err = resume_fails(heap, &out, &[]);
    assert!(err.contains("format version 99"), "{err}");
    // Another heapseg version (with a valid checksum).
    let v = env!("CARGO_PKG_VERSION").as_bytes();
    let at = 12 + 1; // magic, format, length of the version string
    assert_eq!(&good[at..at + v.len()], v);
    let mut b = good.clone();
    b[at] = b'9';
    reseal(&mut b);
    std::fs::write(&ck, &b).unwrap();
    let err = resume_fails(heap, &out, &[]);
    assert!(err.contains("written by heapseg 9"), "{err}");
    // Nothing ran: no outputs.
    assert!(!out.join("final.csv").exists());
    // The right scene resumes from the same file.
    std::fs::write(&ck, &good).unwrap();
    run_ok(heap, &out, 1, &["--resume"]);
    assert!(read(&out.join("final.csv")) == read(&reference("heap").out.join("final.csv")));
}

/// Recompute the trailing checksum of a checkpoint's bytes.
fn reseal(b: &mut [u8]) {
    use sha2::{Digest, Sha256};
    let n = b.len() - 32;
    let sum = Sha256::digest(&b[..n]);
    b[n..].copy_from_slice(&sum);
}

#[test]
fn truncated_or_corrupted_checkpoint_is_refused() {
    let src = heap_with_checkpoint();
    let good = read(&checkpoint::path_in(src));
    let heap = &reference("heap").scene;
    let out = scratch("corrupt").join("out");
    std::fs::create_dir_all(&out).unwrap();
    let ck = checkpoint::path_in(&out);
    let n = good.len();
    let mut flipped = good.clone();
    flipped[n / 2] ^= 0x10;
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("empty", Vec::new(), "truncated"),
        ("5 bytes", good[..5].to_vec(), "truncated"),
        ("header only", good[..40].to_vec(), "truncated"),
        ("half", good[..n / 2].to_vec(), "truncated"),
        ("one byte short", good[..n - 1].to_vec(), "truncated"),
        ("a flipped bit", flipped, "corrupted or truncated"),
        (
            "text",
            b"not a checkpoint\n".to_vec(),
            "not a heapseg checkpoint",
        ),
    ];
    for (what, bytes, reason) in cases {
        std::fs::write(&ck, &bytes).unwrap();
        let err = resume_fails(heap, &out, &[]);
        assert!(err.contains(reason), "{what}: {err}");
    }
}

#[test]
fn resume_without_a_checkpoint_starts_at_zero() {
    let r = reference("heap");
    let out = scratch("fresh").join("out");
    let o = run_ok(&r.scene, &out, 2, &["--resume"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("no checkpoint") && err.contains("starting at t = 0"),
        "{err}"
    );
    assert_same_outputs(&r.out, &out);
}

// --- library level: the decoder, the wall-clock default, the stop flag ---------------

/// A small planar scene (a few initial particles and a short feed) whose set-up is cheap,
/// for decoding many damaged checkpoints.
fn small_scene() -> heapseg::scene::Scene {
    let mut text = heap2().replace("stop = 0.5", "stop = 0.05");
    text = text.replace("duration = 0.6", "duration = 0.08");
    text = text.replace("output_interval = 0.1", "output_interval = 0.0");
    load_str(&text, "small", &[]).unwrap()
}

#[test]
fn decoder_round_trips_and_never_panics_on_damaged_state() {
    let mut scene = small_scene();
    scene.run.checkpoint_interval = Some(0.03);
    let dir = scratch("decoder");
    let mut o = RunOptions::new(&dir);
    o.vtk = false;
    heapseg::engines::native::run(&scene, &o).unwrap();
    let file = checkpoint::path_in(&dir);
    let good = read(&file);
    // Round trip: decoding then encoding gives the same bytes.
    let (sim, prog) = checkpoint::decode::<D2>(&file, &good, &scene).unwrap();
    assert!(
        sim.len() > 10 && sim.pair_count() > 0,
        "{} particles",
        sim.len()
    );
    assert!(
        checkpoint::encode(&sim, &prog) == good,
        "re-encoded bytes differ"
    );
    // The wrong dimension is refused, not misread.
    assert!(checkpoint::decode::<D3>(&file, &good, &scene).is_err());
    // Damage behind a valid checksum: truncations and flipped bytes, each decoded.
    let mut rng = Lcg(12345);
    let n = good.len() - 32;
    let mut cases: Vec<Vec<u8>> = Vec::new();
    for k in 0..150 {
        let cut = 12 + (k * (n - 12)) / 150;
        let mut b = good[..cut].to_vec();
        b.extend_from_slice(&[0u8; 32]);
        cases.push(b);
    }
    for _ in 0..400 {
        let mut b = good.clone();
        for _ in 0..1 + rng.below(3) {
            let at = 12 + rng.below((n - 12) as u64) as usize;
            b[at] = rng.below(256) as u8;
        }
        cases.push(b);
    }
    let (mut refused, mut accepted) = (0, 0);
    for mut b in cases {
        reseal(&mut b);
        let r = heapseg::error::catch_quietly(|| checkpoint::decode::<D2>(&file, &b, &scene));
        match r {
            Err(p) => panic!("decoder panicked: {p}"),
            Ok(Err(e)) => {
                assert!(e.exit_code() == 2, "{e}");
                assert!(e.to_string().contains(&file.display().to_string()), "{e}");
                refused += 1;
            }
            Ok(Ok(_)) => accepted += 1, // a changed number is still a state
        }
    }
    println!("damaged checkpoints: {refused} refused, {accepted} decoded");
    assert!(refused > 150);
}

#[test]
fn wall_clock_checkpoints_and_the_stop_flag() {
    use std::sync::Arc;
    use std::sync::atomic::AtomicUsize;
    let scene = small_scene();
    let dir = scratch("wall");
    let run = |out: &Path, wall: Option<Duration>, stop: Option<usize>, resume: bool| {
        let mut o = RunOptions::new(out);
        o.vtk = false;
        o.checkpoint_wall = wall;
        o.resume = resume;
        o.stop = stop.map(|s| Arc::new(AtomicUsize::new(s)));
        heapseg::engines::native::run(&scene, &o)
    };
    let plain = run(&dir.join("plain"), None, None, false).unwrap();
    assert!(!checkpoint::path_in(&dir.join("plain")).exists());
    // With a zero wall interval: a checkpoint every 64 steps.
    let w = dir.join("wall");
    let a = run(&w, Some(Duration::ZERO), None, false).unwrap();
    let written = a.metrics.extra["checkpoints_written"].as_u64().unwrap();
    assert!(
        written as f64 >= a.metrics.steps as f64 / 64.0 - 1.0,
        "{written}"
    );
    assert_eq!(a.final_frame, plain.final_frame);
    let bytes = a.metrics.extra["checkpoint_bytes"].as_u64().unwrap();
    let secs = a.metrics.extra["checkpoint_write_s"].as_f64().unwrap();
    println!(
        "checkpoint of {} particles: {bytes} bytes ({:.0} per particle), written in {:.2} ms",
        a.metrics.particles,
        bytes as f64 / a.metrics.particles as f64,
        secs * 1e3
    );
    // A stop flag set from the start: interrupted after the first step, then resumed.
    let s = dir.join("stopped");
    let e = run(&s, None, Some(15), false).unwrap_err();
    assert_eq!(e.exit_code(), 130, "{e}");
    assert!(e.to_string().contains("interrupted by SIGTERM"), "{e}");
    let info = checkpoint::info(&checkpoint::path_in(&s)).unwrap();
    assert_eq!(info.steps, 1);
    let b = run(&s, None, None, true).unwrap();
    assert_eq!(b.final_frame, plain.final_frame);
    assert_eq!(b.metrics.kinetic_energy, plain.metrics.kinetic_energy);
}

// --- heapseg run: bad --out, scene keys, domain size -----------------------------------

#[test]
fn unwritable_output_directory_is_exit_2_naming_the_path() {
    let dir = scratch("unwritable");
    let r = reference("heap");
    let file = dir.join("a-file");
    std::fs::write(&file, "keep me\n").unwrap();
    for (out, why) in [
        (file.clone(), "is a file, not a directory"),
        (file.join("sub"), "cannot create the output directory"),
    ] {
        let o = run_cmd(&r.scene, &out, 1, &[]).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains(&format!("--out {}", out.display())), "{err}");
        assert!(err.contains(why), "{err}");
    }
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "keep me\n");
    assert_eq!(
        std::fs::read_dir(&dir).unwrap().count(),
        1,
        "nothing else written"
    );
}

/// A full disk (a 64 kB tmpfs, where this machine lets the test mount one): the run
/// fails with the writer's own error (exit 1), and no temporary or half-written file is
/// left — every frame there is complete.
#[test]
fn a_full_disk_fails_cleanly_leaving_no_partial_file() {
    let dir = scratch("fulldisk");
    let mnt = dir.join("mnt");
    std::fs::create_dir_all(&mnt).unwrap();
    let mounted = Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=64k", "tmpfs"])
        .arg(&mnt)
        .stderr(Stdio::null())
        .status()
        .map(|s| s.success())
        .unwrap_or(false);
    if !mounted {
        eprintln!("a_full_disk: SKIPPED: cannot mount a tmpfs here");
        return;
    }
    let r = reference("pour");
    let out = mnt.join("run");
    let o = run_cmd(&r.scene, &out, 1, &[]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    let mut files = Vec::new();
    let mut stack = vec![out.clone()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).into_iter().flatten().flatten() {
            if e.path().is_dir() {
                stack.push(e.path());
            } else {
                files.push(e.path());
            }
        }
    }
    let broken: Vec<_> = files
        .iter()
        .filter(|f| f.extension().is_some_and(|e| e == "csv"))
        .filter(|f| heapseg::frame::Frame::read_csv(f).is_err())
        .cloned()
        .collect();
    let _ = Command::new("umount").arg(&mnt).status();
    assert!(broken.is_empty(), "half-written frames: {broken:?}");
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("No space left on device"), "{err}");
    assert!(
        !err.contains("last_good"),
        "the disk error is reported as it is: {err}"
    );
    assert!(
        files.iter().all(|f| !f.to_string_lossy().contains(".tmp")),
        "temporary files left: {files:?}"
    );
    assert!(
        files.len() > 1,
        "the run wrote something before the disk filled"
    );
}

#[test]
fn checkpoint_interval_is_validated_and_resume_is_native_only() {
    let r = reference("heap");
    let out = scratch("keys").join("out");
    for v in ["0", "-1", "nan", "inf"] {
        let o = run_cmd(
            &r.scene,
            &out,
            1,
            &["--set", &format!("run.checkpoint_interval={v}")],
        )
        .output()
        .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{v}: {err}");
        assert!(
            err.contains("run.checkpoint_interval") && err.contains("positive"),
            "{err}"
        );
    }
    let o = run_cmd(&r.scene, &out, 1, &["--engine", "yade", "--resume"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("only the native engine"), "{err}");
}

#[test]
fn a_kilometre_domain_is_warned_about_with_its_cost_before_the_run() {
    // 2 mm grains fed into a 1 km box.
    let text = SceneToml::new("huge", 3, [-500.0, -500.0, 0.0], [500.0, 500.0, 1000.0])
        .glass(1e6)
        .pair("glass", "glass", 0.5, 0.5, "")
        .species("s", 0.002, "glass")
        .plane("", [0.0, 0.0, 0.0], [0.0, 0.0, 1.0], "glass")
        .raw(
            r#"
[feed]
region = { min = [-0.01, -0.01, 0.01], max = [0.01, 0.01, 0.03] }
coarse = "s"
rates = { coarse = 50000.0, fine = 0.0 }
velocity = [0.0, 0.0, -0.5]
stop = 0.01
[run]
time_step_fraction = 0.05
duration = 0.01
"#,
        )
        .toml()
        .to_string();
    let dir = scratch("huge");
    let scene = scene_file(&dir, "huge", &text);
    let o = run_ok(&scene, &dir.join("out"), 1, &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("warning: domain: 1.000e3 m across"), "{err}");
    assert!(
        err.contains("free fall of up to") && err.contains("pairs (N = 5.000e2 particles)"),
        "{err}"
    );
    // The reference scenes get no such warning (bench-pour gets one about its feed,
    // which runs near the jamming limit of random insertion; src/scene/cost.rs).
    for e in
        std::fs::read_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join("reference/scenes")).unwrap()
    {
        let p = e.unwrap().path();
        let s = heapseg::scene::load(&p, &[]).unwrap();
        let w = heapseg::scene::cost::warnings(&s);
        let expected = usize::from(p.file_stem().is_some_and(|n| n == "bench-pour"));
        assert_eq!(w.len(), expected, "{}: {w:?}", p.display());
        assert!(
            !w.iter().any(|m| m.starts_with("domain:")),
            "{}",
            p.display()
        );
    }
}
