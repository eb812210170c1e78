//! Heap geometry on any Frame: the heap line, the free surface, the angle of repose and
//! the sampling boxes of Fig. 10.
//!
//! # Coordinates
//! From the scene's `analysis.heap_line`: `origin` O on the heap's vertical axis, unit
//! horizontal `direction` d towards the toe, `up` u = −g/|g|, and lateral l = u × d. A
//! particle at p has s = (p − O)·d (distance along the heap line), h = (p − O)·u
//! (height) and w = (p − O)·l (offset across the line). The slice of Fig. 10 is
//! |w| ≤ width/2.
//!
//! # Free surface
//! The slice is cut into bins of one largest diameter along s. A bin's surface height is
//! the top (h + r) of its highest particle that is *at rest on the heap*: particles
//! moving faster than √(g·d_max) (the speed of a fall through one diameter) are in the
//! feed stream or still flowing and are ignored. An empty bin has no surface.
//!
//! # Heap top and toe
//! The top is the bin of highest surface; the toe is the first bin beyond the top whose
//! surface is less than one largest diameter above the floor (the lowest particle
//! bottom in the slice), or the last non-empty bin. `analysis.heap_line.top`/`toe`
//! fix either.
//!
//! # Angle of repose
//! On each flank, the bins whose surface lies in the middle 70 % of the flank's height
//! (cutting the rounded cap under the feed and the curved toe) are fitted with a least
//! squares line; points more than 2.5 residual standard deviations off are dropped and
//! the line refitted (at most 3 rounds). θ = atan(−slope), with the standard error
//! σ_θ = σ_slope / (1 + slope²) from the regression. A full heap (particles on both
//! sides of the origin) has two flanks, fitted separately and combined by inverse
//! variance weighting.
//!
//! # Sampling boxes (Fig. 10)
//! Top to toe is split into `count` equal intervals of s. A particle belongs to box j
//! when its *centre* is in the slice, its s lies in interval j, and it lies within
//! `depth` of the free surface measured perpendicular to the heap slope: its centre is
//! less than depth / cos θ below the local surface (linear interpolation between bins).
//! The centre rule is used rather than volume shares: the report counts "all particles
//! in the box", and with boxes ≫ particles the two differ by an edge term that averages
//! out. The fine fraction of a box is M_j = Σ m_fine / Σ m (Eq. 91; by volume with equal
//! densities).
//!
//! **A box needs [`MIN_BOX_PARTICLES`] particles for its M_j to count** in the profile
//! and in I_s (Eqs. 94–95); a box with fewer (the toe boxes of a CI-scale heap hold 2–6)
//! keeps its raw M_j in `profile.csv` but is left out, like an empty box. The report's
//! boxes hold hundreds of particles and never meet this. Why: M_j of a box of n
//! particles is a fraction of a handful, and with fines 27× lighter than the coarse one
//! fine sphere decides it — a toe box of two fine spheres has M_j = 1, which alone made a
//! LIGGGHTS case-2 seed's I_s 3.0 against 0.5–0.8 for the other four seeds. Ten
//! particles bound the count noise of M_j near √(M(1−M)/10) ≈ 0.07 at M = 0.05: still
//! large, but no longer a single particle's.
//! The packing fraction of a box is the solid volume of its particles over
//! the box volume Δs · width · depth / cos θ (in a planar scene: the discs' area over
//! Δs · depth / cos θ).
//!
//! # Packing fraction of the heap (bulk)
//! The heap's `packing_fraction` is the solid fraction of its interior, not of the
//! boxes. On each flank the region runs along the heap line from 10 % to 90 % of the way
//! from top to toe, from one largest diameter above the floor up to one largest
//! diameter below the fitted surface line (measured perpendicular to it), across the
//! slice |w| ≤ width/2 (planar: the plane). Each particle counts with the share of its
//! volume inside the region: per boundary the exact share of a sphere (disc) cut by a
//! plane (line), multiplied over the boundaries. That is exact for a particle cut by one
//! boundary; the few at a corner are approximated. The region's volume is exact (a
//! linear surface above a flat bottom). Two flanks: their solid over their volume,
//! summed. A flank whose region is nowhere two largest diameters tall has none, and a
//! region of less than [`MIN_BULK_VOLUMES`] largest-particle volumes in all gives no
//! packing fraction (`None`: a heap under about four diameters high).
//!
//! Decided here (issue 17): the report defines no packing fraction. The mean over the
//! boxes (kept as `surface_packing_fraction`, and per box in the profile) measures the
//! top `depth` below a surface traced through the highest particle of each bin, so it
//! is mostly the loose surface and the voids under its bumps: 0.31–0.39 on the built-in
//! cases, where no glass bead heap is that loose. Its seed-to-seed sd is 0.023–0.047 on
//! the stored LIGGGHTS and YADE frames, so a 0.02 margin needs tens to hundreds of seeds.
//! The bulk region holds 340–950 coarse-particle volumes and gives 0.54–0.60 with an sd
//! of 0.002–0.007 on the same frames (docs/measured/bulk-packing). The one-diameter
//! margins keep out the wall layer on the floor and the rough surface layer; the
//! volume shares keep the count of particles crossing the region's edges from adding
//! noise.

use crate::error::{Error, Result};
use crate::frame::Frame;
use crate::scene::Scene;
use serde::Serialize;

/// Fewest particles in a sampling box for its fine fraction to enter the profile and the
/// segregation index (see the module docs).
pub const MIN_BOX_PARTICLES: usize = 10;

/// Smallest bulk region, in volumes (planar: areas) of the largest particle, that gives a
/// packing fraction (see the module docs).
pub const MIN_BULK_VOLUMES: f64 = 10.0;

/// Heap-line coordinates.
#[derive(Debug, Clone, Copy)]
pub struct HeapAxes {
    pub origin: [f64; 3],
    pub dir: [f64; 3],
    pub up: [f64; 3],
    pub lateral: [f64; 3],
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn unit(a: [f64; 3]) -> [f64; 3] {
    let n = dot(a, a).sqrt();
    [a[0] / n, a[1] / n, a[2] / n]
}

impl HeapAxes {
    /// Axes from an origin, a horizontal direction and gravity.
    pub fn new(origin: [f64; 3], direction: [f64; 3], gravity: [f64; 3]) -> Result<Self> {
        let g = dot(gravity, gravity).sqrt();
        if g.is_nan() || g <= 0.0 {
            return Err(Error::Input(
                "heap analysis needs gravity to tell up from down (scene gravity is zero)".into(),
            ));
        }
        let up = unit([-gravity[0], -gravity[1], -gravity[2]]);
        // Remove any vertical component of the direction.
        let dv = dot(direction, up);
        let d = [
            direction[0] - dv * up[0],
            direction[1] - dv * up[1],
            direction[2] - dv * up[2],
        ];
        if dot(d, d) == 0.0 {
            return Err(Error::Input("heap line direction is vertical".into()));
        }
        let dir = unit(d);
        let lateral = [
            up[1] * dir[2] - up[2] * dir[1],
            up[2] * dir[0] - up[0] * dir[2],
            up[0] * dir[1] - up[1] * dir[0],
        ];
        Ok(Self {
            origin,
            dir,
            up,
            lateral,
        })
    }
    /// (s, h, w) of a point.
    pub fn coords(&self, p: [f64; 3]) -> (f64, f64, f64) {
        let r = [
            p[0] - self.origin[0],
            p[1] - self.origin[1],
            p[2] - self.origin[2],
        ];
        (dot(r, self.dir), dot(r, self.up), dot(r, self.lateral))
    }
    /// The same axes looking the other way (the second flank of a full heap).
    pub fn mirrored(&self) -> Self {
        Self {
            origin: self.origin,
            dir: self.dir.map(|x| -x),
            up: self.up,
            lateral: self.lateral.map(|x| -x),
        }
    }
}

/// Settings of the heap analysis (from the scene's `analysis` table).
#[derive(Debug, Clone)]
pub struct HeapSettings {
    pub axes: HeapAxes,
    pub top: Option<f64>,
    pub toe: Option<f64>,
    pub count: usize,
    pub width: f64,
    pub depth: f64,
    /// Surface bin width, m (default: largest diameter).
    pub bin: f64,
    /// Particles faster than this are not part of the surface, m/s.
    pub rest_speed: f64,
    /// Species index of the fine component, if any.
    pub fine: Option<u32>,
    /// Density per species, kg/m³.
    pub density: Vec<f64>,
    /// Planar scene (packing as area fraction).
    pub planar: bool,
}

impl HeapSettings {
    /// Settings from a scene; errors if the scene has no `[analysis]`.
    pub fn from_scene(scene: &Scene) -> Result<Self> {
        let a = scene.analysis.as_ref().ok_or_else(|| {
            Error::Input(format!(
                "scene {}: has no [analysis] table with a heap_line; add one to analyse heaps",
                scene.name
            ))
        })?;
        let dmax = scene.species.iter().map(|s| s.diameter).fold(0.0, f64::max);
        let g = dot(scene.gravity, scene.gravity).sqrt();
        let fine = scene
            .feed
            .as_ref()
            .and_then(|f| f.fine.as_ref())
            .and_then(|n| scene.species_index(n))
            .map(|i| i as u32);
        let density = scene
            .species
            .iter()
            .map(|s| {
                scene
                    .material(&s.material)
                    .map(|m| m.density)
                    .unwrap_or(f64::NAN)
            })
            .collect();
        Ok(Self {
            axes: HeapAxes::new(a.heap_line.origin, a.heap_line.direction, scene.gravity)?,
            top: a.heap_line.top,
            toe: a.heap_line.toe,
            count: a.boxes.count,
            width: a.boxes.width,
            depth: a.boxes.depth,
            bin: dmax,
            rest_speed: (g * dmax).sqrt(),
            fine,
            density,
            planar: scene.dimension == 2,
        })
    }
}

/// The free surface along one flank.
#[derive(Debug, Clone, Serialize)]
pub struct Surface {
    /// Bin width, m.
    pub bin: f64,
    /// Bin centres s, m (from the origin).
    pub s: Vec<f64>,
    /// Surface height per bin (None: empty bin).
    pub height: Vec<Option<f64>>,
    /// Lowest particle bottom in the slice (the floor), m.
    pub floor: f64,
}

impl Surface {
    /// Surface height at s, interpolated linearly between non-empty bins.
    pub fn at(&self, s: f64) -> Option<f64> {
        let pts: Vec<(f64, f64)> = self
            .s
            .iter()
            .zip(&self.height)
            .filter_map(|(&x, h)| h.map(|h| (x, h)))
            .collect();
        if pts.is_empty() {
            return None;
        }
        if s <= pts[0].0 {
            return Some(pts[0].1);
        }
        for w in pts.windows(2) {
            if s <= w[1].0 {
                let t = (s - w[0].0) / (w[1].0 - w[0].0);
                return Some(w[0].1 + t * (w[1].1 - w[0].1));
            }
        }
        Some(pts[pts.len() - 1].1)
    }
}

/// Free surface of the particles of `frame` with s ≥ 0 (one flank).
pub fn free_surface(frame: &Frame, set: &HeapSettings, axes: &HeapAxes) -> Option<Surface> {
    let mut pts = Vec::new();
    let mut floor = f64::INFINITY;
    for p in &frame.particles {
        let (s, h, w) = axes.coords(p.position);
        if w.abs() > 0.5 * set.width {
            continue;
        }
        floor = floor.min(h - p.radius);
        let v2 = dot(p.velocity, p.velocity);
        if s >= 0.0 && v2 <= set.rest_speed * set.rest_speed {
            pts.push((s, h + p.radius));
        }
    }
    if pts.is_empty() {
        return None;
    }
    let smax = pts.iter().map(|p| p.0).fold(0.0, f64::max);
    let n = (smax / set.bin).floor() as usize + 1;
    let mut height: Vec<Option<f64>> = vec![None; n];
    for (s, top) in pts {
        let k = ((s / set.bin).floor() as usize).min(n - 1);
        height[k] = Some(height[k].map_or(top, |h: f64| h.max(top)));
    }
    Some(Surface {
        bin: set.bin,
        s: (0..n).map(|k| (k as f64 + 0.5) * set.bin).collect(),
        height,
        floor,
    })
}

/// Result of the slope fit on one flank.
#[derive(Debug, Clone, Serialize)]
pub struct Flank {
    /// +1: along the heap line's direction; −1: the mirrored flank of a full heap.
    pub side: i8,
    /// Heap top and toe, horizontal distance from the origin, m.
    pub top: f64,
    pub toe: f64,
    pub top_height: f64,
    pub toe_height: f64,
    pub angle_deg: f64,
    pub stderr_deg: f64,
    /// Surface points used in the final fit.
    pub points: usize,
    pub slope: f64,
    pub intercept: f64,
}

/// Least squares line y = a + b x; returns (a, b, se_b, residual sd).
pub fn linfit(pts: &[(f64, f64)]) -> Option<(f64, f64, f64, f64)> {
    let n = pts.len();
    if n < 3 {
        return None;
    }
    let nf = n as f64;
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / nf;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / nf;
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    if sxx <= 0.0 {
        return None;
    }
    let b = sxy / sxx;
    let a = my - b * mx;
    let ss: f64 = pts.iter().map(|p| (p.1 - a - b * p.0).powi(2)).sum();
    let sd = (ss / (nf - 2.0)).sqrt();
    Some((a, b, sd / sxx.sqrt(), sd))
}

/// [`linfit`] refitted up to three times without the points more than 2.5 residual sd
/// off the line (a grain sitting on the surface, a gap read as surface); stops when
/// nothing is dropped or fewer than 3 points would remain. Returns the fit and the
/// number of points it kept.
pub fn clipped_linfit(mut pts: Vec<(f64, f64)>) -> Option<((f64, f64, f64, f64), usize)> {
    let mut fit = linfit(&pts)?;
    for _ in 0..3 {
        let (a, b, _, sd) = fit;
        let keep: Vec<(f64, f64)> = pts
            .iter()
            .copied()
            .filter(|p| (p.1 - a - b * p.0).abs() <= 2.5 * sd)
            .collect();
        if keep.len() == pts.len() || keep.len() < 3 {
            break;
        }
        pts = keep;
        match linfit(&pts) {
            Some(f) => fit = f,
            None => break,
        }
    }
    Some((fit, pts.len()))
}

/// Find top and toe and fit the slope of one flank.
pub fn fit_flank(surface: &Surface, set: &HeapSettings, side: i8) -> Result<Flank> {
    let filled: Vec<(f64, f64)> = surface
        .s
        .iter()
        .zip(&surface.height)
        .filter_map(|(&s, h)| h.map(|h| (s, h)))
        .collect();
    if filled.len() < 3 {
        return Err(Error::Run(format!(
            "heap analysis: only {} surface bins in the slice; the heap is too small to measure",
            filled.len()
        )));
    }
    let (top, top_h) = match set.top {
        Some(t) => (t, surface.at(t).unwrap_or(filled[0].1)),
        None => filled
            .iter()
            .copied()
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .expect("non-empty"),
    };
    let toe = match set.toe {
        Some(t) => t,
        None => filled
            .iter()
            .filter(|p| p.0 > top)
            .find(|p| p.1 - surface.floor < set.bin)
            .map(|p| p.0)
            .unwrap_or(filled[filled.len() - 1].0),
    };
    let toe_h = surface.at(toe).unwrap_or(surface.floor);
    if toe <= top {
        return Err(Error::Run(format!(
            "heap analysis: toe (s = {toe:.4} m) is not beyond the top (s = {top:.4} m); is the heap line direction right?"
        )));
    }
    let dh = top_h - toe_h;
    let (lo, hi) = (toe_h + 0.15 * dh, top_h - 0.15 * dh);
    let pts: Vec<(f64, f64)> = filled
        .iter()
        .copied()
        .filter(|p| p.0 >= top && p.0 <= toe && p.1 >= lo && p.1 <= hi)
        .collect();
    let n = pts.len();
    let ((a, b, se_b, _), points) = clipped_linfit(pts).ok_or_else(|| {
        Error::Run(format!(
            "heap analysis: only {n} surface points between 15 % and 85 % of the flank height; too few for a slope"
        ))
    })?;
    let angle = (-b).atan().to_degrees();
    let se = (se_b / (1.0 + b * b)).to_degrees();
    Ok(Flank {
        side,
        top,
        toe,
        top_height: top_h,
        toe_height: toe_h,
        angle_deg: angle,
        stderr_deg: se,
        points,
        slope: b,
        intercept: a,
    })
}

/// Angle of repose over the heap's flanks.
#[derive(Debug, Clone, Serialize)]
pub struct Repose {
    pub angle_deg: f64,
    pub stderr_deg: f64,
    pub flanks: Vec<Flank>,
}

/// One sampling box.
#[derive(Debug, Clone, Serialize)]
pub struct SampleBox {
    /// Interval along the heap line, m from the origin.
    pub s_start: f64,
    pub s_end: f64,
    pub particles: usize,
    pub fine_particles: usize,
    /// M_j (None for an empty box or a monodisperse scene).
    pub fine_fraction: Option<f64>,
    pub packing_fraction: f64,
}

/// Everything the heap analysis measures on one frame.
#[derive(Debug, Clone, Serialize)]
pub struct HeapMetrics {
    pub time: f64,
    pub particles: usize,
    pub particles_in_slice: usize,
    pub angle_of_repose_deg: f64,
    pub angle_stderr_deg: f64,
    pub flanks: Vec<Flank>,
    /// Segregation index, Eqs. 94–95, over the non-empty boxes (None: monodisperse).
    pub segregation_index: Option<f64>,
    /// Feed mixing ratio M_i the index refers to.
    pub mixing_ratio: Option<f64>,
    /// M_j per box, heap top first (None: empty box).
    pub fine_fraction_profile: Vec<Option<f64>>,
    /// Solid fraction of the heap's interior (the bulk region of the module docs; None:
    /// the heap is too small for one).
    pub packing_fraction: Option<f64>,
    /// Mean solid fraction of the surface boxes (the top `depth` of the flank).
    pub surface_packing_fraction: f64,
    pub boxes: Vec<SampleBox>,
    pub box_width_m: f64,
    pub box_depth_m: f64,
    /// The format the frame was read from (set by whoever read it; `analyze` does).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub input_format: Option<String>,
    /// What the reader assumed for what the file lacks (no velocities: the heap taken as
    /// settled; no species: radius classes; …).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub notes: Vec<String>,
}

/// Sort the frame into the sampling boxes of one flank.
pub fn sample_boxes(
    frame: &Frame,
    set: &HeapSettings,
    axes: &HeapAxes,
    surface: &Surface,
    flank: &Flank,
) -> Vec<SampleBox> {
    let n = set.count;
    let ds = (flank.toe - flank.top) / n as f64;
    let cos = flank.angle_deg.to_radians().cos().max(1e-6);
    let vdepth = set.depth / cos;
    let mut mass = vec![0.0; n];
    let mut fine_mass = vec![0.0; n];
    let mut solid = vec![0.0; n];
    let mut count = vec![0usize; n];
    let mut fine_count = vec![0usize; n];
    for p in &frame.particles {
        let (s, h, w) = axes.coords(p.position);
        if w.abs() > 0.5 * set.width || s < flank.top || s >= flank.toe {
            continue;
        }
        let Some(surf) = surface.at(s) else { continue };
        if surf - h > vdepth || h > surf {
            continue;
        }
        let j = (((s - flank.top) / ds).floor() as usize).min(n - 1);
        let vol = solid_size(p.radius, set.planar);
        let m = vol
            * set
                .density
                .get(p.species as usize)
                .copied()
                .unwrap_or(f64::NAN);
        count[j] += 1;
        mass[j] += m;
        solid[j] += vol;
        if Some(p.species) == set.fine {
            fine_count[j] += 1;
            fine_mass[j] += m;
        }
    }
    let box_vol = if set.planar {
        ds * vdepth
    } else {
        ds * set.width * vdepth
    };
    (0..n)
        .map(|j| SampleBox {
            s_start: flank.top + j as f64 * ds,
            s_end: flank.top + (j + 1) as f64 * ds,
            particles: count[j],
            fine_particles: fine_count[j],
            fine_fraction: (set.fine.is_some() && mass[j] > 0.0).then(|| fine_mass[j] / mass[j]),
            packing_fraction: solid[j] / box_vol,
        })
        .collect()
}

/// The volume of a sphere of radius `r` (planar: the area of a disc), what the packing
/// fractions count.
fn solid_size(r: f64, planar: bool) -> f64 {
    if planar {
        std::f64::consts::PI * r * r
    } else {
        4.0 / 3.0 * std::f64::consts::PI * r.powi(3)
    }
}

/// The share of a sphere (planar: a disc) of radius `r` on the inner side of a plane
/// (line) whose centre lies `inside` beyond it (negative: outside).
fn share_inside(inside: f64, r: f64, planar: bool) -> f64 {
    if inside >= r {
        return 1.0;
    }
    if inside <= -r {
        return 0.0;
    }
    let t = r + inside; // height of the part inside, 0..2r
    if planar {
        let u = (r - t) / r;
        (u.acos() - u * (1.0 - u * u).sqrt()) / std::f64::consts::PI
    } else {
        t * t * (3.0 * r - t) / (4.0 * r * r * r)
    }
}

/// The solid and the volume (planar: areas) of one flank's bulk region (module docs);
/// (0, 0) when the region is nowhere two largest diameters tall.
pub fn bulk_solid(
    frame: &Frame,
    set: &HeapSettings,
    axes: &HeapAxes,
    surface: &Surface,
    flank: &Flank,
) -> (f64, f64) {
    let len = flank.toe - flank.top;
    let (s0, s1) = (flank.top + 0.1 * len, flank.top + 0.9 * len);
    let bottom = surface.floor + set.bin;
    let norm = (1.0 + flank.slope * flank.slope).sqrt();
    // the surface line lowered by one diameter perpendicular to it: h = c + slope s
    let c = flank.intercept - set.bin * norm;
    let half = 0.5 * set.width;
    let height = |s: f64| c + flank.slope * s - bottom;
    if height(s0).max(height(s1)) < 2.0 * set.bin {
        return (0.0, 0.0);
    }
    let mut solid = 0.0;
    for p in &frame.particles {
        let (s, h, w) = axes.coords(p.position);
        let r = p.radius;
        let mut f = share_inside(s - s0, r, set.planar)
            * share_inside(s1 - s, r, set.planar)
            * share_inside(h - bottom, r, set.planar);
        if f == 0.0 {
            continue;
        }
        f *= share_inside((c + flank.slope * s - h) / norm, r, set.planar);
        if !set.planar {
            f *= share_inside(half - w, r, false) * share_inside(half + w, r, false);
        }
        solid += f * solid_size(r, set.planar);
    }
    // ∫ max(0, c + slope s − bottom) ds over [s0, s1]
    let (a, b) = (height(s0), height(s1));
    let area = if a >= 0.0 && b >= 0.0 {
        0.5 * (a + b) * (s1 - s0)
    } else if a <= 0.0 && b <= 0.0 {
        0.0
    } else {
        // one end below the bottom: the triangle above it
        let (pos, neg) = if a > 0.0 { (a, b) } else { (b, a) };
        0.5 * pos * (s1 - s0) * pos / (pos - neg)
    };
    let volume = if set.planar { area } else { area * set.width };
    (solid, volume)
}

/// The full heap analysis of one frame.
pub fn analyze(frame: &Frame, scene: &Scene) -> Result<HeapMetrics> {
    let set = HeapSettings::from_scene(scene)?;
    analyze_with(
        frame,
        &set,
        scene.feed.as_ref().and_then(|f| f.mixing_ratio),
    )
}

/// The heap analysis with explicit settings (`mi`: the feed mixing ratio).
pub fn analyze_with(frame: &Frame, set: &HeapSettings, mi: Option<f64>) -> Result<HeapMetrics> {
    if frame.is_empty() {
        return Err(Error::Input(
            "heap analysis: the frame has no particles".into(),
        ));
    }
    if set.count < 2 {
        return Err(Error::Input(format!(
            "heap analysis: {} boxes; need at least 2",
            set.count
        )));
    }
    let axes = set.axes;
    let in_slice = frame
        .particles
        .iter()
        .filter(|p| axes.coords(p.position).2.abs() <= 0.5 * set.width)
        .count();
    // A full heap has particles on both sides of the origin (beyond two bins).
    let behind = frame
        .particles
        .iter()
        .filter(|p| {
            let (s, _, w) = axes.coords(p.position);
            w.abs() <= 0.5 * set.width && s < -2.0 * set.bin
        })
        .count();
    let mut flanks = Vec::new();
    let mut boxes = Vec::new();
    let main_surface = free_surface(frame, set, &axes).ok_or_else(|| {
        Error::Run("heap analysis: no particle at rest in the slice along the heap line".into())
    })?;
    let main = fit_flank(&main_surface, set, 1)?;
    boxes.push(sample_boxes(frame, set, &axes, &main_surface, &main));
    let mut bulk = bulk_solid(frame, set, &axes, &main_surface, &main);
    flanks.push(main);
    if behind * 5 >= in_slice && set.top.is_none() {
        let m = axes.mirrored();
        if let Some(surf) = free_surface(frame, set, &m)
            && let Ok(f) = fit_flank(&surf, set, -1)
        {
            boxes.push(sample_boxes(frame, set, &m, &surf, &f));
            let (solid, volume) = bulk_solid(frame, set, &m, &surf, &f);
            bulk = (bulk.0 + solid, bulk.1 + volume);
            flanks.push(f);
        }
    }
    // Combine flanks by inverse-variance weighting.
    let (mut wsum, mut asum) = (0.0, 0.0);
    for f in &flanks {
        let w = 1.0 / (f.stderr_deg * f.stderr_deg).max(1e-12);
        wsum += w;
        asum += w * f.angle_deg;
    }
    let angle = asum / wsum;
    let stderr = (1.0 / wsum).sqrt();
    // Boxes: the main flank's; with two flanks, box j pools both sides' box j.
    let combined: Vec<SampleBox> = (0..set.count)
        .map(|j| {
            let parts: Vec<&SampleBox> = boxes.iter().map(|b| &b[j]).collect();
            if parts.len() == 1 {
                return parts[0].clone();
            }
            let particles = parts.iter().map(|b| b.particles).sum();
            let fine_particles = parts.iter().map(|b| b.fine_particles).sum();
            // Pool M_j weighted by particle count as a proxy for box mass.
            let (mut wm, mut w) = (0.0, 0.0);
            for b in &parts {
                if let Some(m) = b.fine_fraction {
                    wm += m * b.particles as f64;
                    w += b.particles as f64;
                }
            }
            SampleBox {
                s_start: parts[0].s_start,
                s_end: parts[0].s_end,
                particles,
                fine_particles,
                fine_fraction: (w > 0.0).then(|| wm / w),
                packing_fraction: parts.iter().map(|b| b.packing_fraction).sum::<f64>()
                    / parts.len() as f64,
            }
        })
        .collect();
    let profile: Vec<Option<f64>> = combined
        .iter()
        .map(|b| b.fine_fraction.filter(|_| b.particles >= MIN_BOX_PARTICLES))
        .collect();
    let seg = match (mi, set.fine) {
        (Some(mi), Some(_)) => {
            let present: Vec<f64> = profile.iter().flatten().copied().collect();
            Some(super::segregation::segregation_index(&present, mi)?)
        }
        _ => None,
    };
    let surface_packing =
        combined.iter().map(|b| b.packing_fraction).sum::<f64>() / combined.len() as f64;
    let unit = solid_size(0.5 * set.bin, set.planar);
    let packing = (bulk.1 >= MIN_BULK_VOLUMES * unit).then(|| bulk.0 / bulk.1);
    Ok(HeapMetrics {
        time: frame.time,
        particles: frame.len(),
        particles_in_slice: in_slice,
        angle_of_repose_deg: angle,
        angle_stderr_deg: stderr,
        flanks,
        segregation_index: seg,
        mixing_ratio: mi,
        fine_fraction_profile: profile,
        packing_fraction: packing,
        surface_packing_fraction: surface_packing,
        boxes: combined,
        box_width_m: set.width,
        box_depth_m: set.depth,
        input_format: None,
        notes: Vec::new(),
    })
}
