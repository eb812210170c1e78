//! `heapseg slm`: solve the screening layer model, run the report's studies, or
//! benchmark speed against accuracy.
//!
//! ```text
//! heapseg slm PARAMS.toml [--scheme upwind|tvd] [--out DIR]
//! heapseg slm --preset table4|table5|table6|table7 [--dimension 2|3] [--scheme upwind|tvd] [--out DIR]
//! heapseg slm study [--scheme upwind|tvd] [--out DIR]
//! heapseg slm bench [--out DIR] [--quick]   (upwind-bdf, tvd-bdf, tvd-ssp)
//! heapseg slm fit --scene SCENE --profile DIR [--set KEY=VALUE] [--fixed-r] [--out DIR]
//! ```

use crate::error::{Error, Result};
use crate::slm::params::Scheme;
use crate::slm::{self, Dimension, SlmParams, presets};
use clap::{Args, Subcommand};
use std::path::PathBuf;

/// Screening layer model (Section 2.2 of the report): 2D and 3D heaps.
#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct SlmArgs {
    #[command(subcommand)]
    pub command: Option<SlmCommand>,
    /// Parameter file (TOML, SI units; see `heapseg::slm::params`).
    #[arg(value_name = "PARAMS.toml")]
    pub params: Option<PathBuf>,
    /// Use one of the report's tables instead of a file.
    #[arg(long, value_parser = ["table4", "table5", "table6", "table7"])]
    pub preset: Option<String>,
    /// Dimension for a preset: 2 (planar) or 3 (conical); default the table's own.
    #[arg(long)]
    pub dimension: Option<u8>,
    /// Output directory.
    #[arg(long, default_value = "slm-out")]
    pub out: PathBuf,
    /// Flux scheme: overrides `numerics.scheme` of the file or preset. `tvd` runs on
    /// the SSP integrator unless the file sets `numerics.integrator = "bdf"`.
    #[arg(long, value_parser = ["upwind", "tvd"])]
    pub scheme: Option<String>,
}

fn scheme_of(name: &Option<String>) -> Result<Option<Scheme>> {
    match name {
        None => Ok(None),
        Some(n) => Scheme::from_name(n).map(Some).ok_or_else(|| {
            Error::Input(format!(
                "--scheme {n}: must be one of {}",
                Scheme::NAMES.join(", ")
            ))
        }),
    }
}

/// Subcommands of `heapseg slm`.
#[derive(Debug, Subcommand)]
pub enum SlmCommand {
    /// Regenerate the report's studies, Figs. 16–29 (a CSV and an SVG each).
    Study {
        /// Output directory.
        #[arg(long, default_value = "slm-study")]
        out: PathBuf,
        /// Flux scheme of every solve (default: the parameter files' default).
        #[arg(long, value_parser = ["upwind", "tvd"])]
        scheme: Option<String>,
    },
    /// Grid size × tolerance against error (vs a 4× refined reference) and time.
    Bench {
        /// Output directory.
        #[arg(long, default_value = "slm-bench")]
        out: PathBuf,
        /// Fewer grid sizes and tolerances (for a quick look).
        #[arg(long)]
        quick: bool,
    },
    /// Fit Q (and R) to a native DEM ensemble's fine-fraction profile (src/slm_fit.rs).
    Fit {
        /// The DEM scene (file or built-in name), as it was run.
        #[arg(long)]
        scene: String,
        /// Override scene keys, as for the run.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// The native ensemble's directory (`seed-<k>/analysis/metrics.json` inside,
        /// e.g. `verify-out/<case>/native`).
        #[arg(long)]
        profile: PathBuf,
        /// Fit Q only, at R = 0.2.
        #[arg(long)]
        fixed_r: bool,
        /// Output directory (slm_fit.json, slm-fit.svg).
        #[arg(long, default_value = "slm-fit")]
        out: PathBuf,
    },
}

/// Resolve the parameters from a file or a preset.
pub fn params_from_args(args: &SlmArgs) -> Result<SlmParams> {
    let dimension = match args.dimension {
        None => None,
        Some(n) => Some(
            Dimension::from_number(n as i64)
                .ok_or_else(|| Error::Input(format!("--dimension {n}: must be 2 or 3")))?,
        ),
    };
    match (&args.params, &args.preset) {
        (Some(_), Some(_)) => Err(Error::Input(
            "give either a parameter file or --preset, not both".into(),
        )),
        (None, None) => Err(Error::Input(
            "give a parameter file (PARAMS.toml) or --preset table4|table5|table6|table7".into(),
        )),
        (Some(path), None) => {
            if dimension.is_some() {
                return Err(Error::Input(
                    "--dimension applies to --preset; set `dimension = 2|3` in the parameter file"
                        .into(),
                ));
            }
            SlmParams::from_file(path)
        }
        (None, Some(name)) => presets::preset(name, dimension),
    }
}

/// Run `heapseg slm`.
pub fn run(args: SlmArgs) -> Result<()> {
    match args.command {
        Some(SlmCommand::Study { out, scheme }) => {
            let scheme = scheme_of(&scheme)?.unwrap_or(slm::params::DEFAULT_SCHEME);
            let report = slm::study::run_all_with(&out, scheme)?;
            println!("{report}");
            Ok(())
        }
        Some(SlmCommand::Bench { out, quick }) => {
            let table = slm::bench::run(&out, quick)?;
            println!("{table}");
            Ok(())
        }
        Some(SlmCommand::Fit {
            scene,
            set,
            profile,
            fixed_r,
            out,
        }) => {
            let sc = crate::scene::load_any(&scene, &crate::scene::parse_overrides(&set)?)?;
            let dem = crate::studies::slm_fit::DemProfile::from_dir(&profile)?;
            let opts = crate::studies::slm_fit::FitOptions {
                fit_velocity_ratio: !fixed_r,
                ..Default::default()
            };
            let r = crate::studies::slm_fit::fit(&sc.name, &sc, &dem, &opts)?;
            crate::output::ensure_dir(&out)?;
            crate::output::write_json(out.join("slm_fit.json"), &r)?;
            crate::studies::slm_fit::plot(&out.join("slm-fit.svg"), &r)?;
            println!(
                "{}",
                crate::studies::slm_fit::table_markdown(std::slice::from_ref(&r))
            );
            println!("{}", crate::studies::slm_fit::verdict(&r));
            for n in &r.mapping.notes {
                println!("note: {n}");
            }
            Ok(())
        }
        None => {
            let mut params = params_from_args(&args)?;
            if let Some(s) = scheme_of(&args.scheme)? {
                params.numerics.scheme = s;
            }
            let sol = slm::solve(&params)?;
            let summary = slm::study::write_run(&args.out, &sol)?;
            println!("{summary}");
            Ok(())
        }
    }
}
