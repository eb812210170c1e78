//! Running a scene on the real YADE: write the script into `DIR/yade/`, run
//! `yade -n -x heapseg.py` (`-j N` with `--threads N`), stream progress from the script's
//! `heapseg: step=…` lines, read its final frame and fill the common metrics.
//!
//! # YADE's service ports
//! Every `yade` start (2023.02a, `yade/remote.py`) opens a telnet Python prompt (first
//! free port from 9000) and an XMLRPC info server (from 21000), both bound to `''`, i.e.
//! all interfaces, even with `-n -x`; there is no option to turn them off outside MPI
//! mode. The runner puts a `sitecustomize.py` on `PYTHONPATH` that rewrites a bind to
//! `''`/`0.0.0.0` into `127.0.0.1` port 0: the servers stay on loopback, and the kernel
//! gives every run its own free port, so simultaneous runs never race for 9000/21000.
//! The bound addresses are logged as `heapseg-net: 127.0.0.1:PORT`. The shim then runs
//! the system's own `sitecustomize` (Debian ships one), so nothing else changes.
//!
//! The binary can be overridden with `HEAPSEG_YADE`; `HEAPSEG_YADE_TIMEOUT` (seconds)
//! kills a run that takes too long.

use super::output::{self, Progress};
use super::script::{self, Script, ScriptOptions};
use crate::engines::external::{External, TAIL_LINES};
use crate::engines::{Engine, RunMetrics, RunOptions, RunResult, base_metrics, tail_lines};
use crate::error::{Error, Result};
use crate::model::Model;
use crate::scene::Scene;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Name of the working directory inside the output directory.
pub const WORK_DIR: &str = "yade";
/// Folder (inside the working directory) of the `sitecustomize.py` shim.
pub const SITE_DIR: &str = "heapseg-site";
/// Prefix of the shim's log lines.
pub const NET_MARKER: &str = "heapseg-net: ";

/// The `sitecustomize.py` that keeps YADE's servers on loopback (see the module docs).
pub const SITECUSTOMIZE: &str = r#"# heapseg: keep YADE's service sockets (telnet prompt, XMLRPC info) on loopback, on a
# port the kernel chooses, so that simultaneous runs never collide. Written by heapseg.
import os as _os
import socketserver as _socketserver
import sys as _sys

_heapseg_bind = _socketserver.TCPServer.server_bind


def _heapseg_server_bind(self):
    host = self.server_address[0]
    if host in ('', '0.0.0.0'):
        self.server_address = ('127.0.0.1', 0)
    _heapseg_bind(self)
    addr = self.socket.getsockname()
    _sys.stderr.write('heapseg-net: %s:%d\n' % (addr[0], addr[1]))
    _sys.stderr.flush()


_socketserver.TCPServer.server_bind = _heapseg_server_bind


def _heapseg_chain():
    here = _os.path.dirname(_os.path.abspath(__file__))
    for d in _sys.path:
        if not d or _os.path.abspath(d) == here:
            continue
        cand = _os.path.join(d, 'sitecustomize.py')
        if _os.path.isfile(cand):
            import importlib.util
            spec = importlib.util.spec_from_file_location('_heapseg_system_sitecustomize', cand)
            mod = importlib.util.module_from_spec(spec)
            try:
                spec.loader.exec_module(mod)
            except Exception:
                pass
            return


_heapseg_chain()
"#;

/// The YADE program to run.
pub fn yade_program() -> String {
    std::env::var("HEAPSEG_YADE").unwrap_or_else(|_| "yade".into())
}

/// The command that runs the script in `work` with `threads` OpenMP threads.
pub fn command(work: &Path, threads: Option<usize>) -> External {
    let mut e = External::new(yade_program(), work, work.join("output.log"));
    if let Some(n) = threads {
        e.args.push("-j".into());
        e.args.push(n.to_string());
    }
    e.args
        .extend(["-n", "-x", script::SCRIPT_FILE].map(String::from));
    let site = work.join(SITE_DIR);
    let mut pp = site.display().to_string();
    if let Ok(old) = std::env::var("PYTHONPATH")
        && !old.is_empty()
    {
        pp.push(':');
        pp.push_str(&old);
    }
    e.env.push(("PYTHONPATH".into(), pp));
    // no display: YADE must not try to open a GUI
    e.env.push(("DISPLAY".into(), String::new()));
    e.install_hint =
        "install YADE (Debian/Ubuntu: apt-get install yade) or set HEAPSEG_YADE".into();
    e.timeout = std::env::var("HEAPSEG_YADE_TIMEOUT")
        .ok()
        .and_then(|s| s.parse::<f64>().ok())
        .filter(|t| *t > 0.0)
        .map(Duration::from_secs_f64);
    e
}

/// Write the script, its feed file and the loopback shim into `work`, removing the
/// frames of an earlier run.
pub fn prepare(script: &Script, work: &Path) -> Result<()> {
    script.write_to(work)?;
    let post = work.join(script::FRAME_DIR);
    if let Ok(rd) = std::fs::read_dir(&post) {
        for e in rd.flatten() {
            let p = e.path();
            if p.extension().is_some_and(|x| x == "txt" || x == "tmp") {
                std::fs::remove_file(&p).map_err(|err| Error::io(&p, err))?;
            }
        }
    }
    crate::output::ensure_dir(&post)?;
    let site = work.join(SITE_DIR);
    crate::output::ensure_dir(&site)?;
    crate::output::write_atomic(site.join("sitecustomize.py"), SITECUSTOMIZE.as_bytes())
}

/// The loopback addresses the shim reported in a run's output.
pub fn bound_addresses(output: &str) -> Vec<String> {
    output
        .lines()
        .filter_map(|l| {
            l.trim()
                .strip_prefix(NET_MARKER)
                .map(|a| a.trim().to_string())
        })
        .collect()
}

/// Run `scene` on YADE with script options `sopts`.
pub fn run_with(scene: &Scene, opts: &RunOptions, sopts: &ScriptOptions) -> Result<RunResult> {
    run_model(scene, &Model::new(scene)?, opts, sopts)
}

/// [`run_with`] with the scene's [`Model`] already derived.
pub fn run_model(
    scene: &Scene,
    model: &Model,
    opts: &RunOptions,
    sopts: &ScriptOptions,
) -> Result<RunResult> {
    let script = script::generate_with(scene, model, sopts)?;
    for w in &script.warnings {
        eprintln!("warning: yade: {w}");
    }
    let work: PathBuf = opts.out.join(WORK_DIR);
    prepare(&script, &work)?;
    let mut ext = command(&work, opts.threads);
    ext.stop = opts.stop.clone();
    let total = script.steps.max(1);
    let bar = if opts.progress {
        let b = indicatif::ProgressBar::new(total);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "yade {bar:40} {pos}/{len} steps, {msg} [{elapsed_precise} < {eta_precise}]",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        Some(b)
    } else {
        None
    };
    let mut rows: Vec<Progress> = Vec::new();
    let mut last_report = 0u64;
    let mut on_line = |line: &str| {
        if let Some(r) = output::parse_progress(line) {
            rows.push(r);
            match &bar {
                Some(b) => {
                    b.set_position(r.step.min(total));
                    b.set_message(format!("{} particles, KE {:.3e} J", r.particles, r.ke));
                }
                None => {
                    if r.step >= last_report + total / 10 || r.step >= total {
                        last_report = r.step;
                        eprintln!(
                            "yade: step {}/{} t = {:.4} s, {} particles, KE {:.3e} J",
                            r.step, total, r.time, r.particles, r.ke
                        );
                    }
                }
            }
        }
    };
    let result = ext.run(&mut on_line);
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let finished = result?;
    finish(
        scene,
        opts,
        &script,
        &work,
        &finished.output,
        finished.wall_time,
        rows,
        opts.threads,
    )
}

#[allow(clippy::too_many_arguments)]
fn finish(
    scene: &Scene,
    opts: &RunOptions,
    script: &Script,
    work: &Path,
    out: &str,
    wall: Duration,
    rows: Vec<Progress>,
    threads: Option<usize>,
) -> Result<RunResult> {
    let tail = || tail_lines(out, TAIL_LINES);
    // YADE prints a Python traceback and (with -x) still exits 0 in some versions
    if let Some(pos) = out.find("Traceback (most recent call last)") {
        let err = out[pos..]
            .lines()
            .rev()
            .find(|l| !l.trim().is_empty())
            .unwrap_or("")
            .trim()
            .to_string();
        return Err(Error::External {
            program: "yade".into(),
            message: format!(
                "the script raised `{err}` (log: {})",
                work.join("output.log").display()
            ),
            log_tail: tail(),
        });
    }
    let stop = out.lines().find_map(|l| {
        l.trim()
            .strip_prefix(script::STOP_MARKER)
            .map(str::to_string)
    });
    let final_path = work.join(script::FINAL_FRAME);
    let Some(stop) = stop.filter(|_| final_path.exists()) else {
        return Err(Error::External {
            program: "yade".into(),
            message: format!(
                "ended without finishing the script (no `{}` line or no {}; crashed or stopped early?)",
                script::STOP_MARKER.trim(),
                final_path.display()
            ),
            log_tail: tail(),
        });
    };
    let yf = output::read_yade_frame(&final_path, Some(scene.species.len()))?;
    // periodic frames → DIR/frames/*.csv (+ VTK), like the other engines
    let mut pvd: Vec<(f64, String)> = Vec::new();
    let post = work.join(script::FRAME_DIR);
    let mut names: Vec<PathBuf> = std::fs::read_dir(&post)
        .map_err(|e| Error::io(&post, e))?
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("frame_") && n.ends_with(".txt"))
        })
        .collect();
    names.sort();
    if !names.is_empty() {
        crate::output::ensure_dir(opts.out.join("frames"))?;
    }
    let mut ke_series: Vec<(f64, f64)> = Vec::new();
    let dens: Vec<f64> = scene
        .species
        .iter()
        .map(|s| {
            scene
                .material(&s.material)
                .map(|m| m.density)
                .unwrap_or(f64::NAN)
        })
        .collect();
    for (k, p) in names.iter().enumerate() {
        let f = output::read_yade_frame(p, Some(scene.species.len()))?.frame;
        f.write_csv(
            opts.out
                .join("frames")
                .join(format!("frame_{:05}.csv", k + 1)),
        )?;
        ke_series.push((f.time, f.kinetic_energy(&dens)));
        if opts.vtk {
            let name = format!("frame_{:05}.vtu", k + 1);
            crate::output::vtk::write_frame_vtu(opts.out.join("frames").join(&name), &f)?;
            pvd.push((f.time, format!("frames/{name}")));
        }
    }
    if opts.vtk && !pvd.is_empty() {
        crate::output::vtk::write_pvd(opts.out.join("frames.pvd"), &pvd)?;
    }
    if opts.vtk && !scene.walls.is_empty() {
        crate::engines::write_walls(&opts.out, scene)?;
    }
    let version = output::parse_version(out).unwrap_or_else(|| "YADE (unknown version)".into());
    let mut m: RunMetrics = base_metrics(Engine::Yade, &version, scene);
    m.time_step_s = script.dt;
    m.particles = yf.frame.len();
    m.steps = yf.step;
    m.sim_time_s = yf.frame.time;
    m.wall_time_s = wall.as_secs_f64();
    let mut psteps = 0.0;
    let mut prev = (0u64, 0u64);
    for r in &rows {
        psteps += 0.5 * (prev.1 + r.particles) as f64 * r.step.saturating_sub(prev.0) as f64;
        prev = (r.step, r.particles);
    }
    m.particle_steps_per_s = if m.wall_time_s > 0.0 {
        psteps / m.wall_time_s
    } else {
        0.0
    };
    m.kinetic_energy = if ke_series.is_empty() {
        rows.iter().map(|r| (r.time, r.ke)).collect()
    } else {
        ke_series
    };
    m.stop_reason = stop;
    let extra = &mut m.extra;
    extra.insert(
        "threads".into(),
        threads.map(|t| t.into()).unwrap_or(serde_json::Value::Null),
    );
    extra.insert("work_dir".into(), work.display().to_string().into());
    extra.insert("script_notes".into(), serde_json::json!(script.warnings));
    extra.insert(
        "service_sockets".into(),
        serde_json::json!(bound_addresses(out)),
    );
    if let Some(l) = out.lines().find(|l| l.starts_with("heapseg: feed ")) {
        extra.insert("feed".into(), l.trim_start_matches("heapseg: feed ").into());
    }
    if let Some(n) = out
        .lines()
        .find_map(|l| l.strip_prefix("heapseg: removed="))
        .and_then(|v| v.trim().parse::<u64>().ok())
    {
        extra.insert("removed_outside_domain".into(), n.into());
    }
    Ok(RunResult {
        final_frame: yf.frame,
        metrics: m,
    })
}
