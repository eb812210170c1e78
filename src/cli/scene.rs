//! `heapseg scene`: check, show and list scenes.

use crate::error::{Error, Result};
use crate::model::Model;
use crate::scene;
use clap::Subcommand;

#[derive(Debug, Subcommand)]
pub enum SceneCmd {
    /// Validate scene files (or built-in scene names); print a summary of each.
    Check {
        /// Scene files or built-in scene names.
        #[arg(required = true)]
        files: Vec<String>,
        /// Override a key before validation, e.g. `--set pairs.glass/glass.rolling_friction=0.3`.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
    /// Print a built-in scene (or a file, with overrides applied) as TOML.
    Show {
        /// Built-in scene name (see `heapseg scene list`) or a file.
        name: String,
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
    /// List the built-in scenes.
    List,
}

pub fn run(cmd: SceneCmd) -> Result<()> {
    match cmd {
        SceneCmd::Check { files, set } => {
            let ov = scene::parse_overrides(&set)?;
            let mut failed = Vec::new();
            for f in &files {
                // The model refuses what no engine may run (e.g. a time step above the
                // critical one), with the message `run` and `export` give.
                match scene::load_any(f, &ov).and_then(|s| Model::new(&s).map(|m| (s, m))) {
                    Ok((s, m)) => {
                        println!("{f}: ok — {}", summary(&s, &m));
                        for w in scene::cost::warnings(&s) {
                            eprintln!("{f}: warning: {w}");
                        }
                    }
                    Err(e) => {
                        eprintln!("{e}");
                        failed.push((f.clone(), e));
                    }
                }
            }
            match failed.len() {
                0 => Ok(()),
                1 => Err(failed.pop().expect("one").1),
                n => Err(Error::Input(format!(
                    "{n} of {} scenes are invalid: {}",
                    files.len(),
                    failed
                        .iter()
                        .map(|(f, _)| f.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ))),
            }
        }
        SceneCmd::Show { name, set } => {
            let ov = scene::parse_overrides(&set)?;
            if ov.is_empty()
                && !std::path::Path::new(&name).exists()
                && let Some(text) = scene::preset(&name)
            {
                // Validate, then print the file as written (with its comments).
                scene::load_str(text, &format!("preset {name}"), &[])?;
                print!("{text}");
                return Ok(());
            }
            let s = scene::load_any(&name, &ov)?;
            print!("{}", s.to_toml());
            Ok(())
        }
        SceneCmd::List => {
            for (name, text) in scene::PRESETS {
                let desc = scene::load_str(text, name, &[])
                    .map(|s| s.description)
                    .unwrap_or_else(|e| format!("INVALID: {e}"));
                println!("{name:28} {desc}");
            }
            Ok(())
        }
    }
}

/// One line describing a valid scene.
pub fn summary(s: &scene::Scene, m: &Model) -> String {
    let p = &m.plan;
    let mut parts = vec![
        format!("{}D", s.dimension),
        {
            // a polydisperse species shows its size classes: the pair table's rows
            let k = s.size_classes().len();
            if k > s.species.len() {
                let (lo, hi) = s.diameter_range();
                format!(
                    "{} species ({k} size classes, {:.3}–{:.3} mm)",
                    s.species.len(),
                    lo * 1e3,
                    hi * 1e3
                )
            } else {
                format!("{} species", s.species.len())
            }
        },
        format!("{} walls", s.walls.len()),
        format!(
            "dt = {:.3e} s ({:.2} of Rayleigh {:.3e} s; critical {:.3e} s)",
            p.dt,
            p.rayleigh_fraction(),
            p.critical.rayleigh,
            p.critical.critical()
        ),
        format!("{} s ({} steps)", s.run.duration, p.steps),
    ];
    if let Some(f) = &s.feed
        && let Some(r) = f.number_rates(s)
    {
        parts.push(format!(
            "feed {:.0} coarse/s + {:.0} fine/s",
            r.coarse, r.fine
        ));
    }
    if !s.particles.is_empty() {
        parts.push(format!("{} initial particles", s.particles.len()));
    }
    parts.join(", ")
}
