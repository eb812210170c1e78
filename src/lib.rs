//! heapseg: a validation harness for granular heap segregation.
//!
//! One data model (the [`scene::Scene`] in, the [`frame::Frame`] out) shared by the
//! native DEM, the bridges to LIGGGHTS and YADE, the screening layer model and the
//! analysis. See `README.md` for a tour.
//!
//! # Layers
//! The modules form layers; each may import only the layers below it, never one above
//! (`tests/layers.rs` reads every source file and fails on an upward import). Top to
//! bottom:
//!
//! 1. [`cli`] — one file per subcommand; parses arguments, calls the layers below,
//!    prints. No physics and no domain data live here.
//! 2. [`studies`] — questions asked of many runs: calibration against Table 3, the
//!    speed–accuracy trade, the DEM–SLM fit. Uses verification's ensembles and verdicts.
//! 3. [`verify`] — runs ensembles on any engine, keeps stored references, and decides
//!    equivalence between codes.
//! 4. [`slm`] — the screening layer model (Eqs. 39–89); it reads the segregation index
//!    of [`analysis`] and nothing of the DEM.
//! 5. [`analysis`] — reads Frames, whatever made them: heap line, boxes, angle of
//!    repose, segregation index (Eqs. 94–95), ensemble statistics, equivalence tests.
//!    It never runs an engine.
//! 6. [`formats`] — reading the particle files other scripts wrote (a user's own
//!    LIGGGHTS dumps, YADE exports, VTK, any table): format detection, parsers, the
//!    assumptions made for what a file lacks. Above [`engines`] so that it reuses the
//!    bridges' parsers of heapseg's own outputs.
//! 7. [`engines`] — the [`engines::Engine`] seam: running a scene, availability,
//!    input export, declared model differences; the native entry point and the
//!    LIGGGHTS and YADE bridges.
//! 8. [`dem`] — the native DEM's contact laws, walls, neighbour list and step pipeline.
//!    It never imports [`engines`].
//! 9. [`model`] — what every engine must agree on, derived once from a validated scene:
//!    pair table, Hertz–dashpot formulas, run plan and critical steps, feed schedule,
//!    wall meshes.
//! 10. [`scene`] — the scene file: types, loading, validation, presets.
//! 11. [`output`], [`frame`], [`math`], [`atomic`], [`error`] — VTK and plots, the
//!     particle snapshot, the `Dim` trait, atomic writes, typed errors (in that order,
//!     each above the next).

pub mod analysis;
pub mod atomic;
pub mod cli;
pub mod dem;
pub mod engines;
pub mod error;
pub mod formats;
pub mod frame;
pub mod math;
pub mod model;
pub mod output;
pub mod scene;
pub mod slm;
pub mod studies;
pub mod verify;
