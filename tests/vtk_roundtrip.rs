//! VTK output read back by VTK itself (the VTK modules of Debian's `python3-paraview`,
//! or `python3-vtk9`, which conflicts with it): the `.vtu` particle frame must have the
//! right point count, the arrays `radius`, `species`, `id`, `velocity`, `omega` with the
//! values written; the walls `.vtp` must hold one polygon set per wall; the `.pvd` series
//! must list every frame. Also the CSV frame must read back bit-identical with heapseg's
//! own reader.
//!
//! The test needs `/usr/bin/python3` with `vtk`; it skips only when that is missing and
//! the `CI` variable is unset (CI installs python3-paraview, which brings it, so there it
//! always runs).

use heapseg::frame::{Frame, Particle};
use heapseg::output::vtk::{write_frame_vtu, write_pvd, write_walls_vtp};
use std::process::Command;

const PY: &str = "/usr/bin/python3";

fn vtk_available() -> bool {
    Command::new(PY)
        .args(["-c", "import vtk"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false)
}

fn require_vtk() -> bool {
    if vtk_available() {
        return true;
    }
    if std::env::var_os("CI").is_some() {
        panic!("CI is set but {PY} cannot import vtk: install python3-paraview (or python3-vtk9)");
    }
    eprintln!("skipping: {PY} cannot import vtk (apt-get install python3-paraview); CI unset");
    false
}

fn sample_frame() -> Frame {
    let mut f = Frame::new(0.125);
    for i in 0..7u64 {
        let x = i as f64;
        f.particles.push(Particle {
            id: 100 + i,
            species: (i % 2) as u32,
            radius: 0.001 + 1e-5 * x,
            position: [0.01 * x, 0.005, 0.1 / 3.0 + 1e-3 * x],
            velocity: [0.1 * x, -0.2, 1.0 / 7.0],
            omega: Some([0.0, 3.0 * x, 0.0]),
        });
    }
    f
}

fn run_py(script: &str) -> serde_json::Value {
    let out = Command::new(PY)
        .args(["-c", script])
        .output()
        .expect("python runs");
    assert!(
        out.status.success(),
        "python failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "bad JSON from python ({e}): {}",
            String::from_utf8_lossy(&out.stdout)
        )
    })
}

#[test]
fn vtu_is_read_by_vtk_with_all_arrays_and_values() {
    if !require_vtk() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("frame_00000.vtu");
    let frame = sample_frame();
    write_frame_vtu(&path, &frame).unwrap();
    let script = format!(
        r#"
import json, vtk
from vtk.util.numpy_support import vtk_to_numpy
r = vtk.vtkXMLUnstructuredGridReader()
r.SetFileName({path:?})
r.Update()
g = r.GetOutput()
pd = g.GetPointData()
names = [pd.GetArrayName(i) for i in range(pd.GetNumberOfArrays())]
out = {{"points": g.GetNumberOfPoints(), "cells": g.GetNumberOfCells(), "names": names,
       "xyz": vtk_to_numpy(g.GetPoints().GetData()).tolist()}}
out["types"] = {{n: pd.GetArray(n).GetDataTypeAsString() for n in names}}
out["point_type"] = g.GetPoints().GetData().GetDataTypeAsString()
for n in names:
    out[n] = vtk_to_numpy(pd.GetArray(n)).tolist()
print(json.dumps(out))
"#,
        path = path.display().to_string()
    );
    let v = run_py(&script);
    assert_eq!(v["points"], 7);
    assert_eq!(v["cells"], 7);
    let names: Vec<&str> = v["names"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_str().unwrap())
        .collect();
    for want in ["radius", "species", "id", "velocity", "omega"] {
        assert!(names.contains(&want), "array {want} missing from {names:?}");
    }
    // Full precision: coordinates and float arrays are stored as double.
    assert_eq!(v["point_type"], "double");
    for n in ["radius", "velocity", "omega"] {
        assert_eq!(v["types"][n], "double", "{n}");
    }
    for (i, p) in frame.particles.iter().enumerate() {
        assert_eq!(v["radius"][i].as_f64().unwrap(), p.radius);
        assert_eq!(v["species"][i].as_i64().unwrap(), p.species as i64);
        assert_eq!(v["id"][i].as_i64().unwrap(), p.id as i64);
        for k in 0..3 {
            assert_eq!(
                v["xyz"][i][k].as_f64().unwrap(),
                p.position[k],
                "position {i},{k}"
            );
            assert_eq!(
                v["velocity"][i][k].as_f64().unwrap(),
                p.velocity[k],
                "velocity {i},{k}"
            );
            assert_eq!(v["omega"][i][k].as_f64().unwrap(), p.omega.unwrap()[k]);
        }
    }
}

#[test]
fn walls_and_series_are_read_by_vtk() {
    if !require_vtk() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let scene = heapseg::scene::load_any("conical-hopper-ci", &[]).unwrap();
    let walls = dir.path().join("walls.vtp");
    let meshes = heapseg::model::mesh::wall_meshes_at(&scene, 0.0);
    write_walls_vtp(&walls, &scene.name, &meshes).unwrap();
    let frame = sample_frame();
    let mut entries = Vec::new();
    for k in 0..3 {
        let name = format!("frame_{k:05}.vtu");
        write_frame_vtu(dir.path().join(&name), &frame).unwrap();
        entries.push((0.1 * k as f64, name));
    }
    let pvd = dir.path().join("frames.pvd");
    write_pvd(&pvd, &entries).unwrap();
    let script = format!(
        r#"
import json, vtk
from vtk.util.numpy_support import vtk_to_numpy
r = vtk.vtkXMLPolyDataReader()
r.SetFileName({walls:?})
r.Update()
p = r.GetOutput()
wall = vtk_to_numpy(p.GetCellData().GetArray("wall")).tolist()
bounds = p.GetBounds()
pvd = vtk.vtkPVDReader() if hasattr(vtk, "vtkPVDReader") else None
import xml.etree.ElementTree as ET
ds = ET.parse({pvd:?}).getroot().find("Collection").findall("DataSet")
n = []
for d in ds:
    rr = vtk.vtkXMLUnstructuredGridReader()
    rr.SetFileName(__import__("os").path.join(__import__("os").path.dirname({pvd:?}), d.get("file")))
    rr.Update()
    n.append(rr.GetOutput().GetNumberOfPoints())
print(json.dumps({{"polys": p.GetNumberOfPolys(), "walls": sorted(set(wall)), "bounds": bounds,
                  "times": [float(d.get("timestep")) for d in ds], "npoints": n}}))
"#,
        walls = walls.display().to_string(),
        pvd = pvd.display().to_string()
    );
    let v = run_py(&script);
    // Cone: at least 64 segments × 2 triangles (the shared mesh, faceted to 1 % of the
    // smallest radius); outlet plate: the plane clipped to the domain box.
    assert!(v["polys"].as_u64().unwrap() >= 128 + 2);
    assert_eq!(v["walls"], serde_json::json!([0, 1]));
    // The cone's rim radius bounds the x extent; the plate spans the domain.
    let b: Vec<f64> = v["bounds"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert!(
        (b[0] - scene.domain.min[0]).abs() < 1e-9 && (b[1] - scene.domain.max[0]).abs() < 1e-9,
        "{b:?}"
    );
    assert_eq!(v["times"], serde_json::json!([0.0, 0.1, 0.2]));
    assert_eq!(v["npoints"], serde_json::json!([7, 7, 7]));
}

#[test]
fn csv_frame_round_trips_bit_identical() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("f.csv");
    let frame = sample_frame();
    frame.write_csv(&path).unwrap();
    let back = Frame::read_csv(&path).unwrap();
    assert_eq!(back, frame);
    // No temporary file is left behind.
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 1, "{names:?}");
}

#[test]
fn malformed_csv_frames_name_the_line() {
    let good =
        "# heapseg frame time=0.5\nid,species,radius,x,y,z,vx,vy,vz\n1,0,0.001,0,0,0,0,0,0\n";
    assert_eq!(Frame::parse_csv(good, "g.csv").unwrap().len(), 1);
    let cases = [
        (
            good.replace("0.001,0,0,0", "0.001,abc,0,0"),
            "g.csv:3: x = \"abc\": not a number",
        ),
        (
            good.replace("0.001,0,0,0", "0.001,NaN,0,0"),
            "g.csv:3: x = NaN: must be finite",
        ),
        (
            good.replace("0.001", "-0.001"),
            "g.csv:3: radius = -0.001: must be positive",
        ),
        (good.replace(",vz", ""), "g.csv:2: missing column `vz`"),
        (
            good.replace("time=0.5", "time=x"),
            "g.csv:1: time = \"x\": not a number",
        ),
        (
            good.replace("1,0,0.001", "-1,0,0.001"),
            "g.csv:3: id = \"-1\"",
        ),
        (format!("{good}2,0,0.001,0,0\n"), "g.csv:4:"),
    ];
    for (text, want) in cases {
        let e = Frame::parse_csv(&text, "g.csv").unwrap_err().to_string();
        assert!(e.contains(want), "expected {want:?} in {e:?}");
    }
}

/// Read every frame a `frames.pvd` lists with VTK's XML reader, counting the errors and
/// warnings VTK reports; returns (time, point count, error count) per frame.
fn read_series(pvd: &std::path::Path) -> Vec<(f64, usize, usize)> {
    let script = format!(
        r#"
import json, os, vtk
import xml.etree.ElementTree as ET
pvd = {pvd:?}
ds = ET.parse(pvd).getroot().find("Collection").findall("DataSet")
out = []
for d in ds:
    errors = []
    r = vtk.vtkXMLUnstructuredGridReader()
    r.AddObserver("ErrorEvent", lambda o, e: errors.append(e))
    r.AddObserver("WarningEvent", lambda o, e: errors.append(e))
    r.SetFileName(os.path.join(os.path.dirname(pvd), d.get("file")))
    r.Update()
    g = r.GetOutput()
    names = [g.GetPointData().GetArrayName(i) for i in range(g.GetPointData().GetNumberOfArrays())]
    ok = all(n in names for n in ["radius", "species", "id", "velocity"])
    out.append([float(d.get("timestep")), g.GetNumberOfPoints(), len(errors) + (0 if ok else 1)])
print(json.dumps(out))
"#,
        pvd = pvd.display().to_string()
    );
    run_py(&script)
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            (
                r[0].as_f64().unwrap(),
                r[1].as_u64().unwrap() as usize,
                r[2].as_u64().unwrap() as usize,
            )
        })
        .collect()
}

fn run_native(dir: &std::path::Path, sets: &[&str]) {
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/readers/scene.toml");
    let mut cmd = assert_cmd::Command::cargo_bin("heapseg").unwrap();
    cmd.args(["run", scene, "--out"]).arg(dir);
    for s in ["run.duration=0.08", "feed.stop=0.06"].iter().chain(sets) {
        cmd.args(["--set", s]);
    }
    cmd.assert().success();
}

#[test]
fn an_empty_frame_is_a_valid_vtu() {
    if !require_vtk() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    write_frame_vtu(dir.path().join("empty.vtu"), &Frame::new(0.0)).unwrap();
    write_frame_vtu(dir.path().join("full.vtu"), &sample_frame()).unwrap();
    let text = std::fs::read_to_string(dir.path().join("empty.vtu")).unwrap();
    assert!(text.contains(r#"<Piece NumberOfPoints="0" NumberOfCells="0">"#));
    write_pvd(
        dir.path().join("frames.pvd"),
        &[(0.0, "empty.vtu".into()), (0.5, "full.vtu".into())],
    )
    .unwrap();
    assert_eq!(
        read_series(&dir.path().join("frames.pvd")),
        [(0.0, 0, 0), (0.5, 7, 0)]
    );
    // and heapseg reads it back as an empty frame
    let scene = heapseg::scene::load_any("conical-hopper-ci", &[]).unwrap();
    let l =
        heapseg::formats::read(&dir.path().join("empty.vtu"), &scene, &Default::default()).unwrap();
    assert_eq!(l.frame.len(), 0);
}

#[test]
fn every_frame_of_a_run_is_read_by_vtk_including_the_empty_first_one() {
    if !require_vtk() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    run_native(dir.path(), &["run.output_interval=0.02"]);
    let series = read_series(&dir.path().join("frames.pvd"));
    assert!(series.len() >= 5, "{series:?}");
    assert_eq!(series[0].1, 0, "the pour starts empty: {series:?}");
    for (k, (t, n, errors)) in series.iter().enumerate() {
        assert_eq!(*errors, 0, "frame {k} (t = {t}): VTK reported errors");
        let csv = Frame::read_csv(dir.path().join(format!("frames/frame_{k:05}.csv"))).unwrap();
        assert_eq!(*n, csv.len(), "frame {k}");
        assert_eq!(*t, csv.time, "frame {k}");
    }
    let fin = Frame::read_csv(dir.path().join("final.csv")).unwrap();
    assert!(!fin.is_empty());
    assert_eq!(series.last().unwrap().1, fin.len());
}

#[test]
fn with_output_interval_zero_the_final_frame_is_still_written_as_vtk() {
    if !require_vtk() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    run_native(dir.path(), &["run.output_interval=0"]);
    let fin = Frame::read_csv(dir.path().join("final.csv")).unwrap();
    assert!(!fin.is_empty());
    let series = read_series(&dir.path().join("frames.pvd"));
    assert_eq!(series, [(fin.time, fin.len(), 0)]);
    // --no-vtk: none
    let nov = tempfile::tempdir().unwrap();
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/readers/scene.toml");
    assert_cmd::Command::cargo_bin("heapseg")
        .unwrap()
        .args(["run", scene, "--no-vtk", "--out"])
        .arg(nov.path())
        .args(["--set", "run.duration=0.08", "--set", "feed.stop=0.06"])
        .assert()
        .success();
    assert!(!nov.path().join("frames.pvd").exists());
    assert!(!nov.path().join("frames/final.vtu").exists());
}

/// Every frame the LIGGGHTS and YADE bridges write (with periodic output and with only
/// the final frame) is read by VTK without errors, with the point count of the CSV frame
/// of the same name (`final.vtu`: of `final.csv`).
#[test]
fn frames_of_liggghts_and_yade_runs_are_read_by_vtk() {
    if !require_vtk() {
        return;
    }
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/readers/scene.toml");
    for engine in ["liggghts", "yade"] {
        if which(engine).is_none() {
            if std::env::var_os("CI").is_some() {
                panic!("CI is set but {engine} is not installed");
            }
            eprintln!("skipping {engine}: not installed");
            continue;
        }
        for interval in ["0.02", "0"] {
            let dir = tempfile::tempdir().unwrap();
            assert_cmd::Command::cargo_bin("heapseg")
                .unwrap()
                .args(["run", scene, "--engine", engine, "--out"])
                .arg(dir.path())
                .args(["--set", "run.duration=0.08", "--set", "feed.stop=0.06"])
                .args(["--set", &format!("run.output_interval={interval}")])
                .assert()
                .success();
            let pvd = dir.path().join("frames.pvd");
            let text = std::fs::read_to_string(&pvd).unwrap();
            let files: Vec<String> = text
                .lines()
                .filter_map(|l| {
                    let s = l.find("file=\"")? + 6;
                    Some(l[s..s + l[s..].find('"')?].to_string())
                })
                .collect();
            let series = read_series(&pvd);
            assert_eq!(series.len(), files.len());
            if interval == "0" {
                assert_eq!(series.len(), 1, "{engine}: {files:?}");
            } else {
                assert!(series.len() >= 4, "{engine}: {files:?}");
            }
            for ((t, n, errors), f) in series.iter().zip(&files) {
                assert_eq!(*errors, 0, "{engine} {f}: VTK reported errors");
                let csv = if f == "frames/final.vtu" {
                    dir.path().join("final.csv")
                } else {
                    dir.path().join(f.replace(".vtu", ".csv"))
                };
                let c = Frame::read_csv(&csv).unwrap();
                assert_eq!((*t, *n), (c.time, c.len()), "{engine} {f}");
            }
            let fin = Frame::read_csv(dir.path().join("final.csv")).unwrap();
            assert_eq!(series.last().unwrap().1, fin.len(), "{engine}");
        }
    }
}

fn which(program: &str) -> Option<std::path::PathBuf> {
    std::env::var_os("PATH").and_then(|p| {
        std::env::split_paths(&p)
            .map(|d| d.join(program))
            .find(|f| f.is_file())
    })
}
