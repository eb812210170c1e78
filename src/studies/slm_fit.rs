//! DEM vs SLM: fit the screening layer model's penetration rate Q (and velocity ratio
//! R) to the native DEM fine-fraction profile of a segregation case, and set the fitted
//! Q against Eq. 76's prediction. The report claims (Section 4.1.2, under Fig. 14) that
//! DEM profiles "are similar to ones calculated by the screening layer model …
//! conforming the applicability of DEM models for generation of data to be used in the
//! analysis"; this module makes that claim a number: the Q the DEM asks for, its range,
//! how well the SLM can reproduce the DEM profile at all, and how far Eq. 76 is off.
//!
//! # Why the 2D SLM
//!
//! The segregation-slot scenes are a half slot (Fig. 9): a 10 mm deep slot between a
//! front and a back wall, a frictionless symmetry plane at x = 0 and an end wall. The
//! feed pours at the symmetry plane and the flow runs along x only, between the
//! parallel walls: exactly the planar heap of Eqs. 77–83 (flow area a = w, constant),
//! with x = 0 the heap top. The conical 3D model (Eqs. 84–89) spreads the flow over a
//! growing circumference, which the slot does not do. (The report's own DEM runs are
//! called "two-dimensional simulation results", Fig. 13.)
//!
//! # Mapping scene → SLM parameters ([`slm_params`])
//!
//! | SLM parameter | from | why |
//! |---|---|---|
//! | M_i (Eqs. 77–78, 83) | the feed's number rates × particle volumes: fine solids volume / all solids volume | the SLM's M is a solids-volume fraction; the DEM box fraction is by mass (Eq. 91), equal when the densities are (a note says when they are not) |
//! | F_V (Eq. 72) | the same: the feed's net solids volume rate into the simulated (half) system | Eq. 72 is net volume; the half system feeds one flank, as the 2D SLM does |
//! | w (Eq. 72) | the domain's extent across the heap line (the slot depth) | the flow area per unit thickness of the planar model |
//! | φ (cos φ in Eqs. 77–80) | the DEM ensemble's measured angle of repose | the heap the DEM built, not a table value |
//! | L | the DEM heap's toe − top (mean over seeds, from the per-seed heap analysis) | see *Boxes* below |
//! | ε_r, ε_rs, ε_s, ε_sp | 1 − the median packing fraction of the DEM sampling boxes (clamped to [0.3, 0.7]) | the DEM gives one bulk packing; the sub-layers' voidages cannot be told apart from it. The median, not the mean: the boxes at the toe are part-empty |
//! | h_t (Eq. 60) | the DEM box depth (`analysis.boxes.depth`) | the DEM box counts the top `depth` of the heap, the SLM column the flowing layer (plus packed fines); making them the same thickness makes the two counts comparable. The DEM's flowing-layer thickness is not measured (the final frame is at rest) |
//! | end time | the pour time, feed stop − feed start | the DEM profile is taken after the pour; the SLM columns at the end of the pour hold the same material (flowing + packed) |
//! | R (Eq. 79) | 0.2, Tables 4 and 6 (2D) — or fitted jointly with Q (P fixed) | not measurable from a heap at rest |
//! | P (Eqs. 79–80) | 0.01 cm/s, Tables 4, 5 and 7 — or fitted jointly with Q | not measurable from a heap at rest; at the tables' value a sub-second pour packs ~0.1 mm of fines, far below h_t |
//! | Q | fitted | — |
//!
//! Cannot be mapped, and reported as notes with each fit: (1) the DEM feed lands over a
//! band of the heap line (the feed plate's extent, about half the heap at CI scale)
//! while the SLM feeds at x = 0 only; (2) the DEM heap grows and its toe advances
//! during the pour, while the SLM's heap line has its final length L from t = 0;
//! (3) the DEM heap ends at a wall where material piles up, the SLM lets it leave at
//! x = L; (4) the DEM's flowing-layer thickness and the sub-layer voidages, above.
//!
//! # Boxes: the same part of the heap
//!
//! The DEM analysis ([`crate::analysis::heap`]) cuts top to toe of each run's heap into
//! 10 equal intervals along the heap line; the ensemble's box j is the mean of the runs'
//! box j. The SLM's [`crate::slm::box_mixing_ratios`] cuts [x_0, L] = [0, L] into 10
//! equal intervals. With x = s − top and L = toe − top, SLM box j and DEM box j are
//! the same tenth of the heap, top first. (Each run's top and toe differ by a few
//! millimetres; relative positions are what the ensemble averages, so the relative
//! boxes are what must match.) The SLM box value is its fines over its solids,
//! flowing plus packed, Eq. 83 integrated over the box — what a DEM box counts.
//!
//! # Fit
//!
//! Misfit χ²(Q, R) = Σ_j ((M_j^SLM − M_j^DEM)/σ_j)² over the boxes with a DEM value,
//! σ_j = max(SE_j, σ_min): SE_j = sd_j/√n_j the standard error of the ensemble mean
//! (not the 95 % half-width: with two seeds that is 12.7 SE), and σ_min = 0.1 M_i,
//! because two seeds can agree by chance and give SE ≈ 0 (at M_i = 0.01 one fine
//! particle in a box of ~30 coarse ones is a mass fraction of 0.0012 ≈ 0.1 M_i). An
//! SLM box the flow has not reached counts as M = 0. A failed SLM solve counts as
//! χ² = ∞.
//!
//! The 1D fit (R fixed) scans log₁₀ Q on a grid of 13 points, half a decade apart,
//! centred on the natural scale Q_c = F_V M_i/(w L cos φ) (the fines fed per unit plan
//! area of the heap: at Q ≈ Q_c the feed's fines just have time to penetrate over the
//! heap length), widened to include Eq. 76's Q; then golden-section search on log₁₀ Q
//! in the bracket around the best grid point, to 0.01 decades. The misfit is flat in Q
//! at both ends (no segregation below, all fines off at the top above), so the scan
//! finds the valley and the golden search only refines it.
//!
//! Uncertainty: the range of Q with χ² ≤ χ²_min + Δ, Δ = max(1, χ²_min/ν), ν = boxes −
//! 1: Δχ² = 1 is the 68 % interval of one parameter when the model fits (χ²_min ≈ ν);
//! when it does not, the misfit per degree of freedom inflates it (the Birge ratio), so
//! a bad fit does not claim a sharp Q. Each end is found by stepping a factor 2 outward
//! and bisecting (8 halvings, in log Q); an end beyond the scan (misfit flat) is
//! reported as unbounded (`None`).
//!
//! The joint fit profiles R: the 1D fit in Q at R on a log grid over [0.02, 1] (plus
//! the fixed R, so the joint fit is never worse than the 1D one), then golden section
//! on log R around the best grid point.
//!
//! The joint (Q, P) fit does the same over log P from Q_c/1000 to 10 Q_c (plus the
//! fixed P). Reason: in the SLM the only way fines *stay* near the top is the packed
//! sub-layer (Eq. 80); with P of the tables (0.01 cm/s) hardly anything packs in a
//! sub-second pour, the separated fines flow on, and the SLM's column near the top is
//! pinned to M_i by the feed (Eq. 81). A DEM heap deposits as it grows, so P is the
//! SLM's stand-in for deposition, and the parameter the DEM can most plausibly supply
//! besides Q. Q's range and the comparison with Eq. 76 are for the 1D fit (R, P of the
//! tables), the setting in which the report uses Eq. 76.
//!
//! The shape-only fit ([`chi2_shape`]) divides each profile by its own mean over the
//! data boxes before comparing, and fits Q to that (ν = boxes − 2). Reason: the DEM box
//! samples only the top `depth` of a heap that is several times thicker and deposits
//! coarse and fines alike, so fines that percolated below the box are invisible and
//! the DEM level sits below M_i; the SLM column (flowing layer + packed fines over a
//! bed that receives nothing else) holds every fine that has not left at x = L, so its
//! level is pinned to M_i near the top. The shape fit asks whether the SLM gets the
//! *distribution* along the heap line right even where the level differs; the column
//! "DEM level / SLM level" is the ratio of the two means.
//!
//! # Eq. 76
//!
//! Q_76 = [`crate::slm::penetration::q_eq76`] with K = F_V/(1 − ε_rs) (Eq. 74, as
//! [`SlmParams::penetration_rate`] does), the scene's d_s/d_f and d_f, and the
//! constants the code uses for Fig. 29 in 2D ([`crate::slm::study::fig29_correlation`]:
//! p = 2, B = 0.9, A calibrated so that Eq. 76 gives Table 4's Q at M_i = 0.2; the
//! report does not give its A, B, p). With p = 2, d_f drops out of Eq. 76.

use crate::analysis::ensemble::{EnsembleSummary, SeedRun};
use crate::analysis::segregation::segregation_index;
use crate::analysis::stats::MeanCi;
use crate::error::{Error, Result};
use crate::output::plot::{Axes, Series, line_plot};
use crate::scene::Scene;
use crate::slm::params::{Correlation, Dimension, Numerics, Penetration};
use crate::slm::{self, BOXES, SlmParams};
use serde::Serialize;
use std::path::Path;

/// The native DEM ensemble's profile and heap, as the fit needs them.
#[derive(Debug, Clone, Serialize)]
pub struct DemProfile {
    /// Per box, heap top first (None: empty in every run).
    pub boxes: Vec<Option<MeanCi>>,
    /// Mean heap top and toe along the heap line, m from the heap line's origin.
    pub top_m: f64,
    pub toe_m: f64,
    /// Ensemble mean angle of repose, degrees.
    pub angle_deg: f64,
    /// Median packing fraction of the sampling boxes.
    pub packing_fraction: f64,
    /// Segregation index of the ensemble (mean), if any.
    pub segregation_index: Option<f64>,
    /// Where top, toe and packing came from.
    pub source: String,
}

fn median(v: &mut [f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

impl DemProfile {
    /// From an ensemble's runs (in memory).
    pub fn from_runs(runs: &[SeedRun]) -> Result<Self> {
        if runs.is_empty() {
            return Err(Error::Input("DEM vs SLM: no DEM runs".into()));
        }
        let summary = crate::analysis::ensemble::summarize(runs);
        let mut tops = Vec::new();
        let mut toes = Vec::new();
        let mut packing = Vec::new();
        for r in runs {
            if let Some(f) = r.heap.flanks.first() {
                tops.push(f.top);
                toes.push(f.toe);
            }
            packing.extend(
                r.heap
                    .boxes
                    .iter()
                    .filter(|b| b.particles > 0)
                    .map(|b| b.packing_fraction),
            );
        }
        Self::assemble(
            &summary,
            &tops,
            &toes,
            &mut packing,
            format!("{} DEM run(s), in memory", runs.len()),
        )
    }

    /// From an ensemble summary and the runs' heap analyses on disk
    /// (`<dir>/seed-<k>/analysis/metrics.json`, as [`crate::analysis::ensemble::run_ensemble`]
    /// writes them).
    pub fn from_summary_dir(summary: &EnsembleSummary, dir: &Path, seeds: &[u64]) -> Result<Self> {
        let mut tops = Vec::new();
        let mut toes = Vec::new();
        let mut packing = Vec::new();
        for s in seeds {
            let p = dir
                .join(format!("seed-{s}"))
                .join("analysis")
                .join("metrics.json");
            let text = std::fs::read_to_string(&p).map_err(|e| Error::io(&p, e))?;
            let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| Error::Parse {
                file: p.display().to_string(),
                line: e.line(),
                message: e.to_string(),
            })?;
            let flank = &v["flanks"][0];
            if let (Some(t), Some(e)) = (flank["top"].as_f64(), flank["toe"].as_f64()) {
                tops.push(t);
                toes.push(e);
            }
            if let Some(bs) = v["boxes"].as_array() {
                for b in bs {
                    if b["particles"].as_u64().unwrap_or(0) > 0
                        && let Some(pf) = b["packing_fraction"].as_f64()
                    {
                        packing.push(pf);
                    }
                }
            }
        }
        Self::assemble(
            summary,
            &tops,
            &toes,
            &mut packing,
            format!(
                "{} DEM run(s), heap analyses in {}",
                seeds.len(),
                dir.display()
            ),
        )
    }

    /// From a native ensemble's output directory alone (`DIR/seed-*/analysis/metrics.json`,
    /// e.g. `verify-out/<case>/native`): the box statistics are recomputed from the
    /// runs' profiles exactly as [`crate::analysis::ensemble::summarize`] does.
    pub fn from_dir(dir: &Path) -> Result<Self> {
        let rd = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
        let mut seeds: Vec<u64> = rd
            .filter_map(|e| e.ok())
            .filter_map(|e| e.file_name().to_str()?.strip_prefix("seed-")?.parse().ok())
            .collect();
        seeds.sort_unstable();
        if seeds.is_empty() {
            return Err(Error::Input(format!(
                "{}: no seed-<k>/ run directories (give a native ensemble's directory, e.g. verify-out/<case>/native)",
                dir.display()
            )));
        }
        let mut profiles: Vec<Vec<Option<f64>>> = Vec::new();
        let (mut angles, mut se, mut seg, mut pack) = (Vec::new(), None, Vec::new(), Vec::new());
        for s in &seeds {
            let p = dir
                .join(format!("seed-{s}"))
                .join("analysis")
                .join("metrics.json");
            let text = std::fs::read_to_string(&p).map_err(|e| Error::io(&p, e))?;
            let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| Error::Parse {
                file: p.display().to_string(),
                line: e.line(),
                message: e.to_string(),
            })?;
            profiles.push(
                v["fine_fraction_profile"]
                    .as_array()
                    .map(|a| a.iter().map(|x| x.as_f64()).collect())
                    .unwrap_or_default(),
            );
            angles.extend(v["angle_of_repose_deg"].as_f64());
            se = se.or(v["angle_stderr_deg"].as_f64());
            seg.extend(v["segregation_index"].as_f64());
            pack.extend(v["packing_fraction"].as_f64());
        }
        let nbox = profiles.first().map(|p| p.len()).unwrap_or(0);
        let summary = EnsembleSummary {
            angle_deg: MeanCi::of(&angles, se),
            segregation_index: (!seg.is_empty()).then(|| MeanCi::of(&seg, None)),
            fine_fraction: (0..nbox)
                .map(|j| {
                    let v: Vec<f64> = profiles
                        .iter()
                        .filter_map(|p| p.get(j).copied().flatten())
                        .collect();
                    (!v.is_empty()).then(|| MeanCi::of(&v, None))
                })
                .collect(),
            packing_fraction: MeanCi::of(&pack, None),
            wall_time_s: 0.0,
        };
        Self::from_summary_dir(&summary, dir, &seeds)
    }

    fn assemble(
        summary: &EnsembleSummary,
        tops: &[f64],
        toes: &[f64],
        packing: &mut [f64],
        source: String,
    ) -> Result<Self> {
        if tops.is_empty() {
            return Err(Error::Input(format!(
                "DEM vs SLM: no heap top/toe in the DEM analyses ({source})"
            )));
        }
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        Ok(Self {
            boxes: summary.fine_fraction.clone(),
            top_m: mean(tops),
            toe_m: mean(toes),
            angle_deg: summary.angle_deg.mean,
            packing_fraction: median(packing).unwrap_or(summary.packing_fraction.mean),
            segregation_index: summary.segregation_index.map(|s| s.mean),
            source,
        })
    }
}

/// Settings of a fit.
#[derive(Debug, Clone, Serialize)]
pub struct FitOptions {
    /// R of the 1D fit (Tables 4 and 6).
    pub velocity_ratio: f64,
    /// P, m/s (Tables 4, 5, 7: 0.01 cm/s).
    pub packing_rate: f64,
    /// Also fit R jointly with Q.
    pub fit_velocity_ratio: bool,
    /// Also fit P jointly with Q.
    pub fit_packing_rate: bool,
    /// Finite volumes of the SLM solves.
    pub cells: usize,
    /// BDF relative tolerance of the SLM solves.
    pub rtol: f64,
    /// σ_min / M_i (see the module doc).
    pub sigma_floor_relative: f64,
    /// Also fit the shape only ([`chi2_shape`]).
    pub shape_fit: bool,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            velocity_ratio: 0.2,
            packing_rate: 1e-4,
            fit_velocity_ratio: true,
            fit_packing_rate: true,
            cells: 120,
            rtol: 1e-4,
            sigma_floor_relative: 0.1,
            shape_fit: true,
        }
    }
}

/// The SLM parameters of a scene (Q still to be set) and the mapping's notes.
#[derive(Debug, Clone, Serialize)]
pub struct Mapping {
    pub params: SlmParams,
    /// Fine and coarse diameters, m.
    pub fine_diameter: f64,
    pub coarse_diameter: f64,
    /// Eq. 76's constants for this scene.
    pub correlation: Correlation,
    /// What could not be mapped, and other caveats.
    pub notes: Vec<String>,
}

/// Build SLM parameters consistent with `scene` and its DEM heap (module doc, table).
pub fn slm_params(scene: &Scene, dem: &DemProfile, opts: &FitOptions) -> Result<Mapping> {
    let bad = |m: String| Error::Input(format!("DEM vs SLM, scene {}: {m}", scene.name));
    if scene.dimension != 3 {
        return Err(bad(
            "only 3D slot scenes are mapped (a planar DEM scene's feed rate is not a volume rate)"
                .into(),
        ));
    }
    let feed = scene.feed.as_ref().ok_or_else(|| bad("no feed".into()))?;
    let fine_name = feed
        .fine
        .as_ref()
        .ok_or_else(|| bad("the feed is not binary (no fine species)".into()))?;
    let fine = scene
        .species_by_name(fine_name)
        .ok_or_else(|| bad(format!("unknown fine species {fine_name}")))?;
    let coarse = scene
        .species_by_name(&feed.coarse)
        .ok_or_else(|| bad(format!("unknown coarse species {}", feed.coarse)))?;
    let rates = feed
        .number_rates(scene)
        .ok_or_else(|| bad("the feed's rates cannot be resolved".into()))?;
    let (vf, vc) = (rates.fine * fine.volume(), rates.coarse * coarse.volume());
    let feed_rate = vf + vc;
    let mi = vf / feed_rate;
    let analysis = scene
        .analysis
        .as_ref()
        .ok_or_else(|| bad("no [analysis] table".into()))?;
    if analysis.boxes.count != BOXES {
        return Err(bad(format!(
            "{} sampling boxes; the SLM's box mixing ratios use {BOXES}",
            analysis.boxes.count
        )));
    }
    let axes = crate::analysis::heap::HeapAxes::new(
        analysis.heap_line.origin,
        analysis.heap_line.direction,
        scene.gravity,
    )?;
    // Extent of the domain across the heap line (the slot depth) and of the feed
    // region along it.
    let corners = |min: [f64; 3], max: [f64; 3]| {
        (0..8).map(move |k| {
            [
                if k & 1 == 0 { min[0] } else { max[0] },
                if k & 2 == 0 { min[1] } else { max[1] },
                if k & 4 == 0 { min[2] } else { max[2] },
            ]
        })
    };
    let span = |it: &mut dyn Iterator<Item = f64>| {
        it.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        })
    };
    let (wlo, whi) =
        span(&mut corners(scene.domain.min, scene.domain.max).map(|c| axes.coords(c).2));
    let width = whi - wlo;
    let (flo, fhi) = span(&mut corners(feed.region.min, feed.region.max).map(|c| axes.coords(c).0));
    let heap_length = dem.toe_m - dem.top_m;
    if !(heap_length > 0.0 && heap_length.is_finite()) {
        return Err(bad(format!(
            "DEM heap toe ({:.4} m) is not beyond its top ({:.4} m)",
            dem.toe_m, dem.top_m
        )));
    }
    let layer_thickness = analysis.boxes.depth.min(0.5 * heap_length);
    let eps = (1.0 - dem.packing_fraction).clamp(0.3, 0.7);
    let pour = feed.stop_time(&scene.run) - feed.start;
    let mut notes = Vec::new();
    let rho = |s: &crate::scene::Species| scene.material(&s.material).map(|m| m.density);
    if rho(fine) != rho(coarse) {
        notes.push(
            "fine and coarse densities differ: the DEM box fraction is by mass, the SLM's by volume"
                .into(),
        );
    }
    notes.push(format!(
        "DEM feed lands over s = {:.1}–{:.1} mm of the heap line ({:.0} % of L); the SLM feeds at x = 0 only",
        1e3 * flo.max(0.0),
        1e3 * fhi,
        100.0 * (fhi - flo.max(dem.top_m)).max(0.0) / heap_length
    ));
    let (_, dom_end) =
        span(&mut corners(scene.domain.min, scene.domain.max).map(|c| axes.coords(c).0));
    notes.push(if dom_end - dem.toe_m < 2.0 * coarse.diameter {
        "DEM heap grows during the pour and its toe is at the end wall, where material piles up; the SLM heap line has its final length from t = 0 and lets material out at x = L".to_string()
    } else {
        "DEM heap grows during the pour (its toe advances); the SLM heap line has its final length from t = 0 and lets material out at x = L".to_string()
    });
    if width > heap_length {
        notes.push(format!(
            "slot depth w = {:.1} mm exceeds the heap length L = {:.1} mm: the heap is hardly planar",
            1e3 * width,
            1e3 * heap_length
        ));
    }
    if layer_thickness < analysis.boxes.depth {
        notes.push(format!(
            "h_t capped at L/2 = {:.1} mm (box depth {:.1} mm)",
            1e3 * layer_thickness,
            1e3 * analysis.boxes.depth
        ));
    }
    if eps != 1.0 - dem.packing_fraction {
        notes.push(format!(
            "DEM packing fraction {:.3} gives a voidage outside [0.3, 0.7]; clamped to {eps:.2}",
            dem.packing_fraction
        ));
    }
    let params = SlmParams {
        dimension: Dimension::Two,
        mixing_ratio: mi,
        feed_rate,
        layer_thickness,
        heap_length,
        width,
        feeder_opening: 0.0,
        repose_angle: dem.angle_deg,
        penetration: Penetration::Given(0.0),
        velocity_ratio: opts.velocity_ratio,
        packing_rate: opts.packing_rate,
        voidage_remained: eps,
        voidage_segregating: eps,
        voidage_separated: eps,
        voidage_packed: eps,
        numerics: Numerics {
            cells: opts.cells,
            rtol: opts.rtol,
            end_time: pour,
            output_times: vec![pour],
            ..Numerics::default()
        },
    }
    .validated(&format!("SLM parameters of {}", scene.name))?;
    let base = slm::study::fig29_correlation(Dimension::Two);
    let correlation = Correlation {
        size_ratio: fine.diameter / coarse.diameter,
        coarse_diameter: coarse.diameter,
        ..base
    };
    Ok(Mapping {
        params,
        fine_diameter: fine.diameter,
        coarse_diameter: coarse.diameter,
        correlation,
        notes,
    })
}

/// Eq. 76's Q for the mapped parameters (m/s).
pub fn q_eq76(m: &Mapping) -> f64 {
    SlmParams {
        penetration: Penetration::Correlation(m.correlation),
        ..m.params.clone()
    }
    .penetration_rate()
}

/// The SLM box mixing ratios at the end time for (Q, R), P as in `params`.
pub fn slm_boxes(params: &SlmParams, q: f64, r: f64) -> Result<Vec<Option<f64>>> {
    slm_boxes_with(params, q, r, params.packing_rate)
}

/// The SLM box mixing ratios at the end time for (Q, R, P).
pub fn slm_boxes_with(
    params: &SlmParams,
    q: f64,
    r: f64,
    packing: f64,
) -> Result<Vec<Option<f64>>> {
    let p = SlmParams {
        penetration: Penetration::Given(q),
        velocity_ratio: r,
        packing_rate: packing,
        ..params.clone()
    };
    let sol = slm::solve(&p)?;
    Ok(slm::box_mixing_ratios(&sol.model, sol.last()))
}

/// σ_j of the fit (None: box without DEM data).
pub fn sigmas(dem: &DemProfile, mi: f64, opts: &FitOptions) -> Vec<Option<f64>> {
    let floor = opts.sigma_floor_relative * mi;
    dem.boxes
        .iter()
        .map(|b| {
            let b = b.as_ref().filter(|b| b.mean.is_finite())?;
            let se = if b.n >= 2 && b.sd.is_finite() {
                b.sd / (b.n as f64).sqrt()
            } else {
                0.0
            };
            Some(se.max(floor))
        })
        .collect()
}

/// χ² of SLM boxes against the DEM profile.
pub fn chi2(slm_boxes: &[Option<f64>], dem: &DemProfile, sigma: &[Option<f64>]) -> f64 {
    dem.boxes
        .iter()
        .zip(sigma)
        .enumerate()
        .filter_map(|(j, (b, s))| {
            let (b, s) = (b.as_ref()?, (*s)?);
            let m = slm_boxes.get(j).copied().flatten().unwrap_or(0.0);
            Some(((m - b.mean) / s).powi(2))
        })
        .sum()
}

/// χ² of the shapes: each profile divided by its own mean over the boxes with DEM data
/// (σ_j likewise by the DEM mean), so only the shape is compared, not the level.
pub fn chi2_shape(slm_boxes: &[Option<f64>], dem: &DemProfile, sigma: &[Option<f64>]) -> f64 {
    let data: Vec<(f64, f64, f64)> = dem
        .boxes
        .iter()
        .zip(sigma)
        .enumerate()
        .filter_map(|(j, (b, s))| {
            let (b, s) = (b.as_ref()?, (*s)?);
            Some((
                slm_boxes.get(j).copied().flatten().unwrap_or(0.0),
                b.mean,
                s,
            ))
        })
        .collect();
    let n = data.len() as f64;
    let ms = data.iter().map(|d| d.0).sum::<f64>() / n;
    let md = data.iter().map(|d| d.1).sum::<f64>() / n;
    if !(ms > 0.0 && md > 0.0) {
        return f64::INFINITY;
    }
    data.iter()
        .map(|(m, b, s)| ((m / ms - b / md) / (s / md)).powi(2))
        .sum()
}

/// Is the top of a profile richer in fines than its toe? Mean of the top three boxes
/// against the mean of the bottom three (None: too few boxes).
pub fn top_enriched(profile: &[Option<f64>]) -> Option<bool> {
    let n = profile.len();
    if n < 6 {
        return None;
    }
    let mean = |s: &[Option<f64>]| {
        let v: Vec<f64> = s.iter().flatten().copied().collect();
        (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
    };
    Some(mean(&profile[..3])? > mean(&profile[n - 3..])?)
}

/// One evaluated point of the misfit.
#[derive(Debug, Clone, Serialize)]
pub struct Evaluation {
    pub q: f64,
    pub r: f64,
    pub packing_rate: f64,
    pub chi2: f64,
}

/// The misfit function with a log of every SLM solve.
struct Objective<'a> {
    params: &'a SlmParams,
    dem: &'a DemProfile,
    sigma: Vec<Option<f64>>,
    /// Compare shapes ([`chi2_shape`]) instead of values ([`chi2`]).
    shape: bool,
    log: Vec<Evaluation>,
    failures: Vec<String>,
}

impl Objective<'_> {
    fn eval(&mut self, q: f64, s: Setting) -> f64 {
        let Setting { r, p } = s;
        let c = match slm_boxes_with(self.params, q, r, p) {
            Ok(b) if self.shape => chi2_shape(&b, self.dem, &self.sigma),
            Ok(b) => chi2(&b, self.dem, &self.sigma),
            Err(e) => {
                self.failures
                    .push(format!("Q = {q:.3e}, R = {r}, P = {p:.3e}: {e}"));
                f64::INFINITY
            }
        };
        self.log.push(Evaluation {
            q,
            r,
            packing_rate: p,
            chi2: c,
        });
        c
    }
}

/// The parameters besides Q of one SLM solve: R and P.
#[derive(Debug, Clone, Copy)]
struct Setting {
    r: f64,
    p: f64,
}

const GOLDEN: f64 = 0.618_033_988_749_895;

/// Golden-section minimum of `f` on [a, b] to `tol`; returns (x, f(x)).
fn golden(mut f: impl FnMut(f64) -> f64, mut a: f64, mut b: f64, tol: f64) -> (f64, f64) {
    let mut c = b - GOLDEN * (b - a);
    let mut d = a + GOLDEN * (b - a);
    let (mut fc, mut fd) = (f(c), f(d));
    while (b - a).abs() > tol {
        if fc <= fd {
            b = d;
            d = c;
            fd = fc;
            c = b - GOLDEN * (b - a);
            fc = f(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + GOLDEN * (b - a);
            fd = f(d);
        }
    }
    if fc <= fd { (c, fc) } else { (d, fd) }
}

/// Best log₁₀ Q at fixed R: scan, then golden section (module doc).
fn fit_q(obj: &mut Objective, r: Setting, centre: f64, include: f64) -> (f64, f64, (f64, f64)) {
    let lo = (centre - 3.0).min(include - 0.5);
    let hi = (centre + 3.0).max(include + 0.5);
    let n = ((hi - lo) / 0.5).ceil() as usize + 1;
    let grid: Vec<f64> = (0..n).map(|k| lo + 0.5 * k as f64).collect();
    let vals: Vec<f64> = grid.iter().map(|&x| obj.eval(10f64.powf(x), r)).collect();
    let k = vals
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .map(|(k, _)| k)
        .unwrap_or(0);
    let a = grid[k.saturating_sub(1)];
    let b = grid[(k + 1).min(n - 1)];
    let (x, fx) = golden(|x| obj.eval(10f64.powf(x), r), a, b, 0.01);
    let (x, fx) = if vals[k] < fx {
        (grid[k], vals[k])
    } else {
        (x, fx)
    };
    (x, fx, (grid[0], grid[n - 1]))
}

/// A 1D fit in Q with its range.
struct Fit1 {
    q: f64,
    chi2: f64,
    low: Option<f64>,
    high: Option<f64>,
    delta: f64,
    /// The minimum is at an end of the scan (the misfit's plateau): Q is a bound.
    edge: bool,
}

/// The 1D fit in Q at R with its range.
fn fit_with_range(obj: &mut Objective, r: Setting, centre: f64, include: f64, dof: f64) -> Fit1 {
    let (x, c, (lo, hi)) = fit_q(obj, r, centre, include);
    let delta = (c / dof).max(1.0);
    let low = range_side(obj, r, x, c + delta, -1.0, lo);
    let high = range_side(obj, r, x, c + delta, 1.0, hi);
    Fit1 {
        q: 10f64.powf(x),
        chi2: c,
        low,
        high,
        delta,
        edge: (x - lo).abs() < 0.02 || (hi - x).abs() < 0.02,
    }
}

/// Profile the misfit over a second parameter (log₁₀ of it on `grid`, plus `fixed`):
/// the best Q at each grid point, then golden section around the best one.
/// `set(v)` is the setting at parameter value v. Returns (setting, Q, χ²).
fn profile_fit(
    obj: &mut Objective,
    grid: &[f64],
    fixed: f64,
    set: impl Fn(f64) -> Setting,
    centre: f64,
    include: f64,
) -> (Setting, f64, f64) {
    let mut g = grid.to_vec();
    g.push(fixed);
    g.sort_by(f64::total_cmp);
    g.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    let mut best = (g[0], 0.0, f64::INFINITY); // (log v, log Q, χ²)
    for &l in &g {
        let (xq, c, _) = fit_q(obj, set(10f64.powf(l)), centre, include);
        if c < best.2 {
            best = (l, xq, c);
        }
    }
    let k = g.iter().position(|&v| v == best.0).unwrap_or(0);
    let (a, b) = (g[k.saturating_sub(1)], g[(k + 1).min(g.len() - 1)]);
    if b > a {
        let mut at = Vec::new();
        let (l2, c2) = golden(
            |l| {
                let (xq, c, _) = fit_q(obj, set(10f64.powf(l)), centre, include);
                at.push((l, xq));
                c
            },
            a,
            b,
            0.05,
        );
        if c2 < best.2
            && let Some(&(_, xq)) = at.iter().find(|(l, _)| *l == l2)
        {
            best = (l2, xq, c2);
        }
    }
    (set(10f64.powf(best.0)), 10f64.powf(best.1), best.2)
}

/// Range of log₁₀ Q with χ² ≤ `threshold` around `best` (None: beyond the scan).
fn range_side(
    obj: &mut Objective,
    r: Setting,
    best: f64,
    threshold: f64,
    dir: f64,
    limit: f64,
) -> Option<f64> {
    let step = 2f64.log10();
    let mut inside = best;
    let mut outside = None;
    let mut x = best;
    while (limit - x) * dir > 0.0 {
        x = (x + dir * step).clamp(limit.min(best), limit.max(best));
        if obj.eval(10f64.powf(x), r) > threshold {
            outside = Some(x);
            break;
        }
        inside = x;
    }
    let mut out = outside?;
    for _ in 0..8 {
        let mid = 0.5 * (inside + out);
        if obj.eval(10f64.powf(mid), r) > threshold {
            out = mid;
        } else {
            inside = mid;
        }
    }
    Some(10f64.powf(0.5 * (inside + out)))
}

/// The joint (Q, R) fit.
#[derive(Debug, Clone, Serialize)]
pub struct JointFit {
    pub q_m_s: f64,
    pub velocity_ratio: f64,
    pub packing_rate_m_s: f64,
    pub chi2: f64,
    /// χ² / (boxes − 2).
    pub chi2_per_dof: f64,
    pub boxes: Vec<Option<f64>>,
}

/// The shape-only fit (R fixed): [`chi2_shape`] instead of [`chi2`].
#[derive(Debug, Clone, Serialize)]
pub struct ShapeFit {
    pub q_m_s: f64,
    /// The minimum is at an end of the scan: `q_m_s` is only a bound.
    pub at_scan_edge: bool,
    pub q_low_m_s: Option<f64>,
    pub q_high_m_s: Option<f64>,
    pub delta_chi2: f64,
    pub chi2: f64,
    /// χ² / (boxes − 2): the normalisation takes one degree of freedom.
    pub chi2_per_dof: f64,
    pub chi2_per_dof_eq76: f64,
    /// Fitted Q / Eq. 76's Q.
    pub ratio: f64,
    /// SLM boxes at the shape-fitted Q, scaled by DEM mean / SLM mean.
    pub boxes_scaled: Vec<Option<f64>>,
    /// DEM mean / SLM mean over the data boxes.
    pub scale: f64,
}

/// Everything one fit reports.
#[derive(Debug, Clone, Serialize)]
pub struct FitResult {
    pub case: String,
    pub mixing_ratio: f64,
    pub mapping: Mapping,
    pub dem: DemProfile,
    /// σ_j used in χ² (None: no DEM value).
    pub sigma: Vec<Option<f64>>,
    /// Boxes with a DEM value.
    pub data_boxes: usize,
    /// Natural scale Q_c = F_V M_i / (w L cos φ), m/s.
    pub q_scale_m_s: f64,
    /// 1D fit at R = `velocity_ratio`.
    pub velocity_ratio: f64,
    pub q_fit_m_s: f64,
    /// The minimum is at an end of the scan (the misfit is flat there, e.g. Q → 0 is
    /// as good as any small Q): `q_fit_m_s` is only a bound.
    pub q_fit_at_scan_edge: bool,
    /// Ends of the Q range (None: unbounded within the scan).
    pub q_low_m_s: Option<f64>,
    pub q_high_m_s: Option<f64>,
    /// Δχ² used for the range.
    pub delta_chi2: f64,
    pub chi2_fit: f64,
    pub chi2_per_dof_fit: f64,
    /// RMS of SLM − DEM over the data boxes at the fitted Q.
    pub rms_fit: f64,
    pub boxes_fit: Vec<Option<f64>>,
    pub q_eq76_m_s: f64,
    pub chi2_eq76: f64,
    pub chi2_per_dof_eq76: f64,
    pub boxes_eq76: Vec<Option<f64>>,
    /// Fitted Q / Eq. 76's Q.
    pub ratio: f64,
    /// (Q, R) at the fixed P.
    pub joint: Option<JointFit>,
    /// (Q, P) at the fixed R.
    pub joint_packing: Option<JointFit>,
    pub shape: Option<ShapeFit>,
    /// χ² of the flat profile M_j = M_i (no segregation), for scale.
    pub chi2_flat: f64,
    pub segregation_index_fit: Option<f64>,
    pub dem_top_enriched: Option<bool>,
    pub slm_top_enriched: Option<bool>,
    pub solves: usize,
    pub failures: Vec<String>,
    pub wall_time_s: f64,
}

/// Fit Q (and R) of the SLM to the DEM profile of `scene` (module doc).
pub fn fit(case: &str, scene: &Scene, dem: &DemProfile, opts: &FitOptions) -> Result<FitResult> {
    let start = std::time::Instant::now();
    let mapping = slm_params(scene, dem, opts)?;
    let p = &mapping.params;
    if dem.boxes.len() != BOXES {
        return Err(Error::Input(format!(
            "DEM vs SLM, {case}: the DEM profile has {} boxes, the SLM {BOXES}",
            dem.boxes.len()
        )));
    }
    let mi = p.mixing_ratio;
    let sigma = sigmas(dem, mi, opts);
    let data_boxes = sigma.iter().flatten().count();
    if data_boxes < 3 {
        return Err(Error::Input(format!(
            "DEM vs SLM, {case}: only {data_boxes} boxes with DEM data; need 3"
        )));
    }
    let q76 = q_eq76(&mapping);
    let q_scale = p.feed_rate * mi / (p.width * p.heap_length * p.cos_phi());
    let mut obj = Objective {
        params: p,
        dem,
        sigma: sigma.clone(),
        shape: false,
        log: Vec::new(),
        failures: Vec::new(),
    };
    let r0 = opts.velocity_ratio;
    let centre = q_scale.log10();
    let include = if q76 > 0.0 { q76.log10() } else { centre };
    let dof = (data_boxes - 1) as f64;
    let base = Setting {
        r: r0,
        p: p.packing_rate,
    };
    let f1 = fit_with_range(&mut obj, base, centre, include, dof);
    let (q_fit, chi2_fit, q_low, q_high, delta) = (f1.q, f1.chi2, f1.low, f1.high, f1.delta);
    let boxes_fit = slm_boxes(p, q_fit, r0)?;
    let boxes_eq76 = slm_boxes(p, q76, r0)?;
    let chi2_eq76 = chi2(&boxes_eq76, dem, &sigma);
    let flat = vec![Some(mi); BOXES];
    let chi2_flat = chi2(&flat, dem, &sigma);
    let diffs: Vec<f64> = dem
        .boxes
        .iter()
        .zip(&boxes_fit)
        .filter_map(|(d, s)| Some(s.unwrap_or(0.0) - d.as_ref()?.mean))
        .collect();
    let rms_fit = (diffs.iter().map(|d| d * d).sum::<f64>() / diffs.len() as f64).sqrt();
    let jdof = (data_boxes as f64 - 2.0).max(1.0);
    let joint = if opts.fit_velocity_ratio {
        // log₁₀ R from 0.02 to 1, plus the fixed R, so the joint fit is never worse.
        let grid: Vec<f64> = (0..7).map(|k| -1.7 + k as f64 * (1.7 / 6.0)).collect();
        let set = |r: f64| Setting { r, ..base };
        let (st, q, c) = profile_fit(&mut obj, &grid, r0.log10(), set, centre, include);
        Some(JointFit {
            q_m_s: q,
            velocity_ratio: st.r,
            packing_rate_m_s: st.p,
            chi2: c,
            chi2_per_dof: c / jdof,
            boxes: slm_boxes_with(p, q, st.r, st.p)?,
        })
    } else {
        None
    };
    let joint_packing = if opts.fit_packing_rate {
        // log₁₀ P from Q_c/1000 to 10 Q_c, plus the fixed P (if > 0).
        let lc = q_scale.log10();
        let grid: Vec<f64> = (0..7).map(|k| lc - 3.0 + k as f64 * (4.0 / 6.0)).collect();
        let fixed = if p.packing_rate > 0.0 {
            p.packing_rate.log10()
        } else {
            grid[0]
        };
        let set = |l: f64| Setting { p: l, ..base };
        let (st, q, c) = profile_fit(&mut obj, &grid, fixed, set, centre, include);
        Some(JointFit {
            q_m_s: q,
            velocity_ratio: st.r,
            packing_rate_m_s: st.p,
            chi2: c,
            chi2_per_dof: c / jdof,
            boxes: slm_boxes_with(p, q, st.r, st.p)?,
        })
    } else {
        None
    };
    let shape = if opts.shape_fit {
        let mut sobj = Objective {
            params: p,
            dem,
            sigma: sigma.clone(),
            shape: true,
            log: Vec::new(),
            failures: Vec::new(),
        };
        let sdof = (data_boxes as f64 - 2.0).max(1.0);
        let f = fit_with_range(&mut sobj, base, centre, include, sdof);
        let (q, c, low, high, d) = (f.q, f.chi2, f.low, f.high, f.delta);
        obj.log.append(&mut sobj.log);
        obj.failures.append(&mut sobj.failures);
        let boxes = slm_boxes(p, q, r0)?;
        let mean_over = |v: &dyn Fn(usize) -> f64| {
            let idx: Vec<usize> = (0..BOXES).filter(|&j| sigma[j].is_some()).collect();
            idx.iter().map(|&j| v(j)).sum::<f64>() / idx.len() as f64
        };
        let md = mean_over(&|j| dem.boxes[j].map_or(0.0, |b| b.mean));
        let ms = mean_over(&|j| boxes[j].unwrap_or(0.0));
        let scale = if ms > 0.0 { md / ms } else { f64::NAN };
        Some(ShapeFit {
            q_m_s: q,
            at_scan_edge: f.edge,
            q_low_m_s: low,
            q_high_m_s: high,
            delta_chi2: d,
            chi2: c,
            chi2_per_dof: c / sdof,
            chi2_per_dof_eq76: chi2_shape(&boxes_eq76, dem, &sigma) / sdof,
            ratio: q / q76,
            boxes_scaled: boxes.iter().map(|b| b.map(|b| b * scale)).collect(),
            scale,
        })
    } else {
        None
    };
    let filled: Vec<f64> = boxes_fit.iter().flatten().copied().collect();
    let dem_means: Vec<Option<f64>> = dem.boxes.iter().map(|b| b.map(|b| b.mean)).collect();
    Ok(FitResult {
        case: case.to_string(),
        mixing_ratio: mi,
        sigma,
        data_boxes,
        q_scale_m_s: q_scale,
        velocity_ratio: r0,
        q_fit_m_s: q_fit,
        q_fit_at_scan_edge: f1.edge,
        q_low_m_s: q_low,
        q_high_m_s: q_high,
        delta_chi2: delta,
        chi2_fit,
        chi2_per_dof_fit: chi2_fit / dof,
        rms_fit,
        segregation_index_fit: segregation_index(&filled, mi).ok(),
        dem_top_enriched: top_enriched(&dem_means),
        slm_top_enriched: top_enriched(&boxes_fit),
        boxes_fit,
        q_eq76_m_s: q76,
        chi2_eq76,
        chi2_per_dof_eq76: chi2_eq76 / dof,
        boxes_eq76,
        ratio: q_fit / q76,
        joint,
        joint_packing,
        shape,
        chi2_flat,
        solves: obj.log.len() + 3,
        failures: obj.failures,
        wall_time_s: start.elapsed().as_secs_f64(),
        mapping,
        dem: dem.clone(),
    })
}

/// One sentence on what the fit says: whether any Q > 0 beats no segregation, and how
/// Eq. 76's Q does.
pub fn verdict(r: &FitResult) -> String {
    let flat = r.chi2_flat / (r.data_boxes - 1) as f64;
    let e76 = format!(
        "Eq. 76's Q gives χ²/ν = {:.2} ({:.1}× the flat profile's)",
        r.chi2_per_dof_eq76,
        r.chi2_eq76 / r.chi2_flat.max(1e-300)
    );
    if r.chi2_fit >= 0.95 * r.chi2_flat || (r.q_fit_at_scan_edge && r.q_low_m_s.is_none()) {
        format!(
            "No Q > 0 fits the DEM profile better than no segregation (χ²/ν {:.2} vs {flat:.2} flat): the SLM cannot reproduce this DEM profile at R = {}; {e76}.",
            r.chi2_per_dof_fit, r.velocity_ratio
        )
    } else if r.chi2_per_dof_fit > 3.0 {
        format!(
            "Best Q = {:.2e} m/s ({:.2}× Eq. 76) improves on no segregation (χ²/ν {:.2} vs {flat:.2}) but does not fit (χ²/ν ≫ 1): the SLM gets the DEM profile's shape only roughly; {e76}.",
            r.q_fit_m_s, r.ratio, r.chi2_per_dof_fit
        )
    } else {
        format!(
            "Fitted Q = {:.2e} m/s ({:.2}× Eq. 76) reproduces the DEM profile within its noise (χ²/ν {:.2}); {e76}.",
            r.q_fit_m_s, r.ratio, r.chi2_per_dof_fit
        )
    }
}

fn sci(v: f64) -> String {
    format!("{v:.2e}")
}

/// The DEM vs SLM tables (Markdown): the fit of the values at R = 0.2 against Eq. 76,
/// then the joint (Q, R) fit and the shape-only fit.
pub fn table_markdown(results: &[FitResult]) -> String {
    let mut s = String::from(
        "| case | M_i | fitted Q (m/s), R = 0.2 | Q range (Δχ²) | Eq. 76 Q (m/s) | fitted / Eq. 76 | χ²/ν fit | χ²/ν Eq. 76 | χ²/ν flat (M_j = M_i) | I_s DEM / SLM fit | top-enriched DEM / SLM fit |\n|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let yn = |b: Option<bool>| match b {
        Some(true) => "yes",
        Some(false) => "no",
        None => "—",
    };
    let lo_s = |v: Option<f64>| v.map(sci).unwrap_or_else(|| "→ 0".into());
    let hi_s = |v: Option<f64>| v.map(sci).unwrap_or_else(|| "→ ∞".into());
    // A minimum on the misfit's plateau at an end of the scan is a bound, not a value.
    let q_s = |q: f64, edge: bool, low: Option<f64>| match (edge, low) {
        (true, None) => format!("≤ {}", sci(q)),
        (true, Some(_)) => format!("≥ {}", sci(q)),
        _ => sci(q),
    };
    let ratio_s = |x: f64, edge: bool, low: Option<f64>| match (edge, low) {
        (true, None) => format!("≤ {x:.2}"),
        (true, Some(_)) => format!("≥ {x:.2}"),
        _ => format!("{x:.2}"),
    };
    let f2 = |v: Option<f64>| v.map(|v| format!("{v:.2}")).unwrap_or_else(|| "—".into());
    for r in results {
        let dof = (r.data_boxes - 1) as f64;
        s.push_str(&format!(
            "| {} | {:.3} | {} | {} – {} ({:.1}) | {} | {} | {:.2} | {:.2} | {:.2} | {} / {} | {} / {} |\n",
            r.case,
            r.mixing_ratio,
            q_s(r.q_fit_m_s, r.q_fit_at_scan_edge, r.q_low_m_s),
            lo_s(r.q_low_m_s),
            hi_s(r.q_high_m_s),
            r.delta_chi2,
            sci(r.q_eq76_m_s),
            ratio_s(r.ratio, r.q_fit_at_scan_edge, r.q_low_m_s),
            r.chi2_per_dof_fit,
            r.chi2_per_dof_eq76,
            r.chi2_flat / dof,
            f2(r.dem.segregation_index),
            f2(r.segregation_index_fit),
            yn(r.dem_top_enriched),
            yn(r.slm_top_enriched),
        ));
    }
    s.push_str(
        "\n| case | joint fit Q (m/s), R (χ²/ν) | joint fit Q (m/s), P (m/s) (χ²/ν) | shape-only Q (m/s), R = 0.2 | shape Q range | shape Q / Eq. 76 | shape χ²/ν fit | shape χ²/ν Eq. 76 | DEM level / SLM level |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in results {
        let joint = r
            .joint
            .as_ref()
            .map(|j| {
                format!(
                    "{}, {:.3} ({:.2})",
                    sci(j.q_m_s),
                    j.velocity_ratio,
                    j.chi2_per_dof
                )
            })
            .unwrap_or_else(|| "—".into());
        let joint_p = r
            .joint_packing
            .as_ref()
            .map(|j| {
                format!(
                    "{}, {} ({:.2})",
                    sci(j.q_m_s),
                    sci(j.packing_rate_m_s),
                    j.chi2_per_dof
                )
            })
            .unwrap_or_else(|| "—".into());
        match &r.shape {
            Some(sh) => s.push_str(&format!(
                "| {} | {} | {} | {} | {} – {} | {} | {:.2} | {:.2} | {:.2} |\n",
                r.case,
                joint,
                joint_p,
                q_s(sh.q_m_s, sh.at_scan_edge, sh.q_low_m_s),
                lo_s(sh.q_low_m_s),
                hi_s(sh.q_high_m_s),
                ratio_s(sh.ratio, sh.at_scan_edge, sh.q_low_m_s),
                sh.chi2_per_dof,
                sh.chi2_per_dof_eq76,
                sh.scale
            )),
            None => s.push_str(&format!(
                "| {} | {} | {} | — | — | — | — | — | — |\n",
                r.case, joint, joint_p
            )),
        }
    }
    s
}

/// Plot one fit: the DEM profile (mean and ± σ), the SLM at the fitted Q, at Eq. 76's
/// Q, and at the joint fit, against the relative position along the heap line.
pub fn plot(path: &Path, r: &FitResult) -> Result<()> {
    let n = BOXES as f64;
    let xs = |j: usize| (j as f64 + 0.5) / n;
    let pts = |v: &[Option<f64>]| -> Vec<(f64, f64)> {
        v.iter()
            .enumerate()
            .filter_map(|(j, m)| m.map(|m| (xs(j), m)))
            .collect()
    };
    let dem_mean: Vec<Option<f64>> = r.dem.boxes.iter().map(|b| b.map(|b| b.mean)).collect();
    let band = |sign: f64| -> Vec<Option<f64>> {
        r.dem
            .boxes
            .iter()
            .zip(&r.sigma)
            .map(|(b, s)| Some(b.as_ref()?.mean + sign * (*s)?))
            .collect()
    };
    let mut series = vec![
        Series::line_points("DEM native (ensemble mean)", pts(&dem_mean)),
        Series::line("DEM + σ (fit weight)", pts(&band(1.0))),
        Series::line("DEM − σ", pts(&band(-1.0))),
        Series::line_points(
            format!(
                "SLM, fitted Q = {:.2e} m/s (R = {})",
                r.q_fit_m_s, r.velocity_ratio
            ),
            pts(&r.boxes_fit),
        ),
        Series::line_points(
            format!("SLM, Eq. 76 Q = {:.2e} m/s", r.q_eq76_m_s),
            pts(&r.boxes_eq76),
        ),
    ];
    if let Some(j) = &r.joint {
        series.push(Series::line_points(
            format!(
                "SLM, joint fit Q = {:.2e}, R = {:.3}",
                j.q_m_s, j.velocity_ratio
            ),
            pts(&j.boxes),
        ));
    }
    if let Some(j) = &r.joint_packing {
        series.push(Series::line_points(
            format!(
                "SLM, joint fit Q = {:.2e}, P = {:.2e}",
                j.q_m_s, j.packing_rate_m_s
            ),
            pts(&j.boxes),
        ));
    }
    if let Some(sh) = &r.shape {
        series.push(Series::line_points(
            format!("SLM, shape fit Q = {:.2e} (× {:.2})", sh.q_m_s, sh.scale),
            pts(&sh.boxes_scaled),
        ));
    }
    series.push(Series::line(
        format!("feed M_i = {}", r.mixing_ratio),
        vec![(0.0, r.mixing_ratio), (1.0, r.mixing_ratio)],
    ));
    line_plot(
        path,
        &Axes {
            title: format!("DEM vs SLM: {}", r.case),
            x_label: "position along heap line (0 = top, 1 = toe)".into(),
            y_label: "fine fraction of box".into(),
            x_range: Some((0.0, 1.0)),
            y_range: None,
        },
        &series,
    )
}

/// The "DEM vs SLM" section of the verify report: one fit per segregation case (binary
/// feed) with a native DEM ensemble, a table, a plot per case (`slm-fit-<case>.svg`)
/// and `slm_fit.json` in `report_dir`. The native runs' heap analyses are read from
/// `out/<case>/native/seed-<k>/analysis/` (where `verify` runs them). A case that
/// cannot be fitted is listed with the reason; it does not fail the report.
pub fn verify_section(
    report_dir: &Path,
    out: &Path,
    cases: &[crate::verify::Case],
    outcomes: &[(String, Vec<crate::verify::EngineOutcome>)],
) -> Result<String> {
    let opts = FitOptions::default();
    let mut results = Vec::new();
    let mut skipped = Vec::new();
    for case in cases {
        let binary = case
            .scene
            .feed
            .as_ref()
            .is_some_and(|f| f.fine.is_some() && f.mixing_ratio.is_some_and(|m| m > 0.0));
        if !binary {
            continue;
        }
        let native = outcomes
            .iter()
            .find(|(c, _)| *c == case.label)
            .and_then(|(_, o)| {
                o.iter()
                    .find(|o| o.engine == crate::engines::Engine::Native)
            });
        let Some((native, summary)) = native.and_then(|o| Some((o, o.summary.as_ref()?))) else {
            skipped.push(format!("{}: no native DEM ensemble", case.label));
            continue;
        };
        let dir = out.join(&case.label).join("native");
        let res = DemProfile::from_summary_dir(summary, &dir, &native.seeds)
            .and_then(|dem| fit(&case.label, &case.scene, &dem, &opts));
        match res {
            Ok(r) => {
                plot(&report_dir.join(format!("slm-fit-{}.svg", r.case)), &r)?;
                results.push(r);
            }
            Err(e) => skipped.push(format!("{}: {e}", case.label)),
        }
    }
    if results.is_empty() && skipped.is_empty() {
        return Ok(String::new());
    }
    crate::output::write_json(report_dir.join("slm_fit.json"), &results)?;
    let mut md = String::from("## DEM vs SLM\n\n");
    md.push_str(
        "The 2D screening layer model (Eqs. 77–83) with the scene's M_i, feed rate and slot depth, the DEM heap's length, angle and packing, h_t = box depth, run to the end of the pour; Q fitted to the native DEM box profile by χ² with σ = max(SE, 0.1 M_i), range where χ² ≤ χ²_min + max(1, χ²_min/ν); Eq. 76 with the code's Fig. 29 constants (p = 2, B = 0.9, A from Table 4). χ²/ν ≫ 1 means the SLM cannot reproduce the DEM profile at any Q; χ²/ν flat is the misfit of no segregation at all (M_j = M_i), the bar any fit must clear. \"≤\" marks a minimum on the misfit's plateau at the end of the scan (a bound, not a value), \"→ 0\"/\"→ ∞\" a range end beyond the scan (three decades either side of Q_c = F_V M_i/(w L cos φ)). Second table: Q fitted jointly with R, and with P, and Q fitted to the shape only (each profile divided by its own mean: the DEM boxes see only the top h_t of the heap, so their level need not be M_i). Method and mapping: `src/slm_fit.rs`; numbers: `slm_fit.json`.\n\n",
    );
    md.push_str(&table_markdown(&results));
    md.push('\n');
    for r in &results {
        md.push_str(&format!(
            "### {}\n\n![DEM vs SLM](slm-fit-{}.svg)\n\nL = {:.1} mm, φ = {:.1}°, ε = {:.2}, h_t = {:.1} mm, w = {:.1} mm, pour {:.2} s; {} SLM solves in {:.1} s{}.\n\n",
            r.case,
            r.case,
            1e3 * r.mapping.params.heap_length,
            r.mapping.params.repose_angle,
            r.mapping.params.voidage_segregating,
            1e3 * r.mapping.params.layer_thickness,
            1e3 * r.mapping.params.width,
            r.mapping.params.numerics.end_time,
            r.solves,
            r.wall_time_s,
            if r.failures.is_empty() {
                String::new()
            } else {
                format!(", {} failed", r.failures.len())
            }
        ));
        md.push_str(&format!("{}\n\n", verdict(r)));
        for n in &r.mapping.notes {
            md.push_str(&format!("- {n}\n"));
        }
        md.push('\n');
    }
    for s in &skipped {
        md.push_str(&format!("- not fitted: {s}\n"));
    }
    Ok(md)
}

/// Append [`verify_section`] to `report_dir/report.md`.
pub fn append_verify_section(
    report_dir: &Path,
    out: &Path,
    cases: &[crate::verify::Case],
    outcomes: &[(String, Vec<crate::verify::EngineOutcome>)],
) -> Result<()> {
    let section = verify_section(report_dir, out, cases, outcomes)?;
    if section.is_empty() {
        return Ok(());
    }
    let path = report_dir.join("report.md");
    let mut md = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
    md.push('\n');
    md.push_str(&section);
    crate::output::write_atomic(&path, md.as_bytes())
}
