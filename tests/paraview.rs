//! ParaView, for real: the VTK series that heapseg writes for every engine open in
//! ParaView 5.11's own readers (headless `pvbatch`, under `xvfb-run` without a display),
//! step by step, with no reader error and the right number of points at every step —
//! the empty frame at t = 0 included — and `heapseg view` draws the final heap into a PNG.
//!
//! The expected counts are the particles of the CSV frame written beside each `.vtu`,
//! so a frame that ParaView reads with points missing (or cannot read) fails the test.
//! Skips (saying why) only when `pvbatch` or `xvfb-run` is absent and `CI` is unset; in
//! CI (`.ci/run` installs python3-paraview and xvfb) it must run.

mod common;
use common::SceneToml;
use heapseg::engines::{Engine, RunOptions};
use heapseg::output::view::ParaView;
use heapseg::scene::Scene;
use std::path::Path;

/// A 60-particle pour into a small glass box: frames every 0.03 s from t = 0 (empty).
fn pour() -> Scene {
    SceneToml::new("pv-pour", 3, [0.0; 3], [0.012, 0.012, 0.03])
        .glass(1e6)
        .pair("glass", "glass", 0.5, 0.5, "")
        .species("coarse", 0.002, "glass")
        .species("fine", 0.0012, "glass")
        .open_box([0.0; 3], [0.012, 0.012, 0.03], "glass")
        .raw(
            r#"
[feed]
region = { min = [0.002, 0.002, 0.012], max = [0.010, 0.010, 0.02] }
coarse = "coarse"
fine = "fine"
rates = { coarse = 600.0, fine = 400.0 }
velocity = [0.0, 0.0, -0.2]
stop = 0.06
[run]
time_step_fraction = 0.2
duration = 0.09
output_interval = 0.03
"#,
        )
        .load()
}

fn paraview(test: &str) -> Option<ParaView> {
    let pv = ParaView::find();
    if common::require(pv.is_some(), "ParaView's pvbatch (or xvfb-run)", test) {
        pv
    } else {
        None
    }
}

/// Reads the series and the walls with ParaView's readers; prints one line per step.
const READ_PY: &str = r#"
import sys
from paraview.simple import *
pvd, walls = sys.argv[1], sys.argv[2]
r = PVDReader(FileName=pvd)
ts = r.TimestepValues
ts = list(ts) if hasattr(ts, '__len__') else [ts]
for t in ts:
    r.UpdatePipeline(t)
    print('STEP %r %d' % (t, r.GetDataInformation().GetNumberOfPoints()))
if walls:
    w = XMLPolyDataReader(FileName=[walls])
    w.UpdatePipeline()
    print('WALLS %d' % w.GetDataInformation().GetNumberOfCells())
"#;

/// Open DIR/frames.pvd (and DIR/walls.vtp) in ParaView; compare every step's point count
/// with the CSV frame of the same index.
fn check_series(pv: &ParaView, dir: &Path, engine: &str) {
    let script = dir.join("read.py");
    std::fs::write(&script, READ_PY).unwrap();
    let walls = dir.join("walls.vtp");
    let walls_arg = if walls.is_file() {
        walls.clone().into_os_string()
    } else {
        Default::default()
    };
    let out = pv
        .run_script(&script, &[dir.join("frames.pvd").as_os_str(), &walls_arg])
        .unwrap_or_else(|e| panic!("{engine}: {e}"));
    for l in out.lines() {
        let low = l.to_ascii_lowercase();
        assert!(
            !low.contains("error") && !low.contains("warning"),
            "{engine}: ParaView reported a problem:\n{out}"
        );
    }
    let entries = heapseg::output::vtk::read_pvd(dir.join("frames.pvd")).unwrap();
    let steps: Vec<usize> = out
        .lines()
        .filter_map(|l| l.strip_prefix("STEP "))
        .map(|l| l.split_whitespace().nth(1).unwrap().parse().unwrap())
        .collect();
    assert_eq!(
        steps.len(),
        entries.len(),
        "{engine}: ParaView saw {} steps, frames.pvd lists {}:\n{out}",
        steps.len(),
        entries.len()
    );
    assert!(steps.len() >= 3, "{engine}: {out}");
    if entries[0].0 == 0.0 {
        assert_eq!(
            steps[0], 0,
            "{engine}: the t = 0 frame is empty before the feed"
        );
    } else {
        eprintln!("{engine}: first frame at t = {} s", entries[0].0);
    }
    for ((t, file), n) in entries.iter().zip(&steps) {
        let csv = dir.join(file).with_extension("csv");
        let want = if csv.is_file() {
            heapseg::frame::Frame::read_csv(&csv).unwrap().len()
        } else {
            // the final frame: its CSV is the run's final.csv
            heapseg::frame::Frame::read_csv(dir.join("final.csv"))
                .unwrap()
                .len()
        };
        assert_eq!(*n, want, "{engine}: step t = {t} ({file})");
    }
    assert!(
        *steps.last().unwrap() > 20,
        "{engine}: the feed inserted particles"
    );
    if walls.is_file() {
        let cells: usize = out
            .lines()
            .find_map(|l| l.strip_prefix("WALLS "))
            .unwrap()
            .trim()
            .parse()
            .unwrap();
        assert!(cells >= 5, "{engine}: walls.vtp has {cells} cells");
    }
}

fn run_engine(engine: Engine, dir: &Path) {
    let mut o = RunOptions::new(dir);
    o.vtk = true;
    o.threads = Some(1);
    let r = engine
        .run(&pour(), &o)
        .unwrap_or_else(|e| panic!("{engine}: {e}"));
    heapseg::engines::write_outputs(dir, &r).unwrap();
    heapseg::engines::write_final_vtk(&o, &r).unwrap();
}

#[test]
fn native_series_opens_in_paraview_at_every_step() {
    let Some(pv) = paraview("native_series") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    run_engine(Engine::Native, dir.path());
    check_series(&pv, dir.path(), "native");
}

#[test]
fn external_engines_series_open_in_paraview() {
    let Some(pv) = paraview("external_series") else {
        return;
    };
    for engine in [Engine::Liggghts, Engine::Yade] {
        if !common::require(engine.available(), &engine.to_string(), "external_series") {
            continue;
        }
        let dir = tempfile::tempdir().unwrap();
        run_engine(engine, dir.path());
        check_series(&pv, dir.path(), engine.name());
    }
}

/// PNG width and height from the IHDR chunk.
fn png_size(bytes: &[u8]) -> (u32, u32) {
    assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n"), "not a PNG");
    let w = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
    let h = u32::from_be_bytes(bytes[20..24].try_into().unwrap());
    (w, h)
}

#[test]
fn view_draws_the_final_heap() {
    let dir = tempfile::tempdir().unwrap();
    run_engine(Engine::Native, dir.path());
    // The SVG side view works everywhere: one series per species, every particle drawn.
    let svg = dir.path().join("side.svg");
    let names = vec!["coarse".to_string(), "fine".to_string()];
    let p = heapseg::cli::view::view(dir.path(), Some(&svg), &names, true).unwrap();
    assert!(!p.paraview);
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.contains("coarse") && text.contains("fine"), "legend");
    let Some(_) = paraview("view_png") else {
        return;
    };
    let p = heapseg::cli::view::view(dir.path(), None, &names, false).unwrap();
    assert!(p.paraview);
    assert_eq!(p.path, dir.path().join("heap.png"));
    let bytes = std::fs::read(&p.path).unwrap();
    assert_eq!(png_size(&bytes), (1400, 600));
    // The same picture of the empty t = 0 frame: the heap must add to it.
    let blank = dir.path().join("blank.png");
    let frame0 = dir.path().join("frames/frame_00000.vtu");
    heapseg::cli::view::view(&frame0, Some(&blank), &names, false).unwrap();
    let blank_len = std::fs::read(&blank).unwrap().len();
    assert!(
        bytes.len() > blank_len + 2000,
        "the heap picture ({} bytes) is hardly more than an empty one ({blank_len} bytes)",
        bytes.len()
    );
    // nothing half-written is left beside it
    let stray: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp."))
        .collect();
    assert!(stray.is_empty(), "{stray:?}");
}
