//! The step pipeline: kick–drift, neighbour list (rebuilt when a particle has moved its
//! allowance: skin/2, or more for a particle that was fast at the build — see
//! [`crate::dem::neighbor::Allowance`]), feed (with the tank; inserted particles join the list without a rebuild),
//! forces (one pass per chunk of particles: gravity, pairs, walls; then the pairs that
//! cross chunks and the CDT torque — see [`crate::dem::neighbor`]), kick, checks — each
//! stage timed (`pairs`: the chunk pass; `gather`: the cross-chunk/CDT pass).
//!
//! A step whose caller steps again without reading the particles (between outputs:
//! [`Sim::step_then`], [`Sim::run_steps`], [`Sim::run_until`], the native engine's loop)
//! runs the next step's kick–drift in that last pass, per chunk, after the closing kick:
//! one sweep of the particle arrays and, on several threads, one join less per step
//! (issue 13: on the 2500-particle `bench-pour` the separate pass took 19 µs of a
//! 280 µs step on 1 thread and 23 µs of 200 on 2). Both paths call the same [`kick_drift`], so the bits
//! are the same (`tests/dem_determinism.rs`). Every step that ends with the energy check
//! runs unfused, so the check, and [`Sim::last_good`], see a whole step.
//!
//! # Instability checks
//! A step stops the run with [`Error::Run`] naming the particle when
//! - a position or velocity is not finite;
//! - an overlap exceeds [`MAX_OVERLAP`] (30 %) of the smaller radius of the pair (of the
//!   particle's radius at a wall) — far beyond any physical Hertz contact, it means the
//!   step is too large or a particle has tunnelled through a wall;
//! - (every [`CHECK_EVERY`] steps, scenes without moving walls) the mechanical energy
//!   (kinetic + gravitational) exceeds by more than 5 % the energy the particles brought
//!   in (initial and inserted, minus removed): contacts only dissipate, so energy growth
//!   is numerical.
//!
//! The engine keeps the last [`Frame`] that passed the checks ([`Sim::last_good`]).

use super::contact::batch::{LANES, PairBatch, PairIn};
use super::contact::rolling::{RollingModel, cdt_explicit_torque, cdt_torque};
use super::contact::{self, ContactKin, ContactParams};
use super::neighbor::{self, CrossOut, Grid, PairList};
use super::particles::{Kind, NewParticle, Particles};
use super::team;
use super::walls::{WallDef, WallGeom};
use crate::error::{Error, Result};
use crate::frame::{Frame, Particle};
use crate::math::{Dim, V3, Vector};
use crate::model::feed::{self, Insertion};
use crate::model::hertz::effective_restitution;
use crate::model::{CriticalSteps, Model};
use crate::scene::{Scene, Tank};
use std::time::{Duration, Instant};

/// Overlap limit as a fraction of the smaller radius.
pub const MAX_OVERLAP: f64 = 0.3;

/// An overlap past [`MAX_OVERLAP`] that the current approach speed would take more than
/// this many steps to build is blamed on the load, not on the time step.
const SQUEEZE_STEPS: f64 = 20.0;
/// Steps between energy checks.
pub const CHECK_EVERY: u64 = 64;
/// `run.skin_max` when the scene leaves it out.
pub const DEFAULT_SKIN_MAX: u8 = 7;
/// Steps of flight at its speed that a particle's allowance level covers at a list build
/// ([`Sim::level_of`]).
pub const SKIN_FLIGHT_STEPS: f64 = 48.0;
/// A feed particle whose place stays taken this long after its scheduled time is dropped, s.
pub const RETRY_LIMIT: f64 = 0.5;

/// `v` split at `ends` when `on`, else `n` empty slices (a list the scene does not keep).
fn parts_or_empty<T>(on: bool, v: &mut [T], ends: Vec<usize>, n: usize) -> Vec<&mut [T]> {
    if on {
        neighbor::split_parts(v, ends.into_iter())
    } else {
        (0..n).map(|_| <&mut [T]>::default()).collect()
    }
}

/// The `cdt-relative` cap share of a particle with `count` contacts.
#[inline(always)]
fn share_of(count: u16) -> f32 {
    1.0 / f32::from(count.max(1))
}

/// [`Sim::roll_share`] from the pair list: per particle 1 / max(n, 1) with n the pairs and
/// walls whose contact state is allocated, i.e. that touched after the last force pass
/// (this pass has not looked at them yet). Integer counts, so the same for any order.
fn contact_shares<D: Dim>(
    list: &PairList<D>,
    n: usize,
    count: &mut Vec<u16>,
    share: &mut Vec<f32>,
) {
    count.clear();
    count.resize(n, 0);
    // Without branches: about half the slots touch, in no order a predictor could learn.
    for i in 0..n {
        let (a, b) = (
            list.first_start[i] as usize,
            list.first_start[i + 1] as usize,
        );
        let mut own = 0u16;
        for s in &list.slots[a..b] {
            let t = u16::from(s.h != neighbor::FREE);
            own += t;
            count[s.j as usize] += t;
        }
        let (a, b) = (list.wall_start[i] as usize, list.wall_start[i + 1] as usize);
        for s in &list.walls[a..b] {
            own += u16::from(s.h != neighbor::FREE);
        }
        count[i] += own;
    }
    share.clear();
    share.extend(count.iter().map(|&c| share_of(c)));
}

/// Wall-clock time per stage.
#[derive(Debug, Clone, Default)]
pub struct Timers {
    /// The kick–drift pass of the steps that run it on its own (the others run it in the
    /// previous step's closing pass, timed in `gather`).
    pub integrate: Duration,
    pub feed: Duration,
    pub neighbor: Duration,
    pub pairs: Duration,
    /// The cross-chunk sums, the CDT torques, the closing kick and, between outputs, the
    /// next step's kick–drift (one pass).
    pub gather: Duration,
    pub checks: Duration,
}

impl Timers {
    pub fn as_json(&self) -> serde_json::Value {
        serde_json::json!({
            "integrate_s": self.integrate.as_secs_f64(),
            "feed_s": self.feed.as_secs_f64(),
            "neighbor_s": self.neighbor.as_secs_f64(),
            "pairs_s": self.pairs.as_secs_f64(),
            "gather_s": self.gather.as_secs_f64(),
            "checks_s": self.checks.as_secs_f64(),
        })
    }
}

/// A running simulation in dimension `D`.
pub struct Sim<D: Dim> {
    pub(super) scene: Scene,
    pub p: Particles<D>,
    pub(super) pairs: PairList<D>,
    /// ContactParams per (species i, species j): index i * ns + j.
    pub(super) params: Vec<ContactParams>,
    /// ContactParams per (species, wall): index s * nw + w.
    pub(super) wall_params: Vec<ContactParams>,
    pub(super) walls: Vec<WallDef>,
    /// Per wall: for a plane at rest, its point, normal and the in-dimension unit normal
    /// the contacts take (`None` inside when the plane's normal has no in-plane part), so
    /// that the wall loop tests a plane with one dot product instead of a call, a match
    /// and a normalisation per contact.
    pub(super) still_planes: Vec<Option<StillPlane<D>>>,
    /// Particle kinds: size classes of the species (= species without `size_spread`);
    /// `params`, `wall_params`, `p.kinds` and `p.species` are indexed by them.
    pub(super) ns: usize,
    /// Species of each kind, and each species' first kind.
    pub(super) kind_species: Vec<u32>,
    pub(super) kind_base: Vec<usize>,
    pub(super) gravity: D::V,
    pub(super) g3: V3,
    /// Potential reference: U = m (g·c_low − g·x) ≥ 0 in the domain.
    pub(super) g_dot_low: f64,
    pub(super) dt: f64,
    pub(super) time: f64,
    pub(super) steps: u64,
    pub(super) particle_steps: u64,
    pub(super) skin: f64,
    /// The largest allowance level (`run.skin_max` − 1; 0: every particle's allowance is
    /// skin/2, the classic Verlet list; [`neighbor::Allowance`], [`Sim::level_of`]).
    pub(super) max_level: u8,
    /// Per level 1 / (1 + level)², rounded up a little: the kick–drift scales each
    /// particle's squared displacement by its entry, so that one maximum says whether
    /// every particle is still within its own allowance (entry 0 is exactly 1).
    level_scale: Vec<f64>,
    pub(super) cell_min: f64,
    pub(super) plane_y: f64,
    pub(super) any_cdt: bool,
    /// Some pair uses `epsd`: contacts keep a rolling spring ([`PairList::roll`]).
    pub(super) any_epsd: bool,
    /// The CDT pairs run `cdt-explicit` (validation keeps it apart from `cdt`).
    pub(super) cdt_explicit: bool,
    pub(super) needs_w_mid: bool,
    /// Some pair or wall uses `cdt-relative`: each force pass reads every particle's cap
    /// share from [`Sim::roll_share`] and counts its contacts for the next pass.
    pub(super) cdt_relative: bool,
    /// Per particle 1 / max(n, 1), n its contacts touching after the last force pass
    /// (pairs and walls; f32, so 1/n to 7 digits): scratch of the force pass, derived from
    /// the pair list's contact states, so a checkpoint needs none of it
    /// ([`contact_shares`]).
    roll_share: Vec<f32>,
    /// Per particle its touching contacts, counted by the force pass (the pairs in its
    /// chunk's walk, the cross-chunk ones in the gather), which then turns them into the
    /// next pass's [`Sim::roll_share`]; also the scratch of [`contact_shares`].
    roll_count: Vec<u16>,
    /// [`Sim::roll_share`] holds the counts of the last force pass for the particles as
    /// they are now: cleared by a rebuild (it permutes and removes particles); a particle
    /// appended since makes `roll_share` shorter than n. Otherwise the pass starts with
    /// [`contact_shares`], which gives the same counts from the list.
    roll_valid: bool,
    /// The rolling model of every species pair, when they share one (the pair batch then
    /// runs on SIMD lanes; [`crate::dem::contact::batch`]).
    pub(super) pair_model: Option<RollingModel>,
    pub(super) moving_walls: bool,
    pub(super) wall_disp_at_build: f64,
    pub(super) feed: Vec<Insertion>,
    /// Next schedule entry to try.
    pub(super) feed_next: usize,
    /// Schedule entries blocked at their first try, waiting at the feed region.
    pub(super) pending: Vec<usize>,
    pub(super) inserted: usize,
    pub(super) feed_postponed: usize,
    pub(super) feed_dropped: usize,
    pub(super) insert_retries: u64,
    pub(super) insert_dropped: usize,
    pub(super) tank: Option<(Tank, f64)>,
    pub(super) tank_offset: f64,
    pub(super) next_id: u64,
    pub(super) removed: usize,
    pub(super) rebuilds: u64,
    pub(super) energy_in: f64,
    pub(super) last_good: Frame,
    pub(super) crit: CriticalSteps,
    /// `Some(max |x − x_build|²)` between a step that ran the next step's kick–drift in its
    /// closing pass ([`Sim::step_then`] with `next_follows`) and that next step: the
    /// particles are then mid-step, and nothing may read them until it has run.
    pub(super) predrift: Option<f64>,
    /// Pair batches (about 10 kB each) kept between force passes, one per thread of the
    /// team ([`team::run`]): making one per job and step (default values, a copy to the heap, an
    /// allocation) cost 2 % of a small pour's instructions. Scratch, except that a lane
    /// keeps the coefficients of its last pair-table entry (`PairBatch::push_keyed`):
    /// valid because `params` never changes in a `Sim`'s life.
    batches: BatchPool<D>,
    pub timers: Timers,
}

/// Spare pair batches and their pending lists ([`Sim::batches`]).
type BatchPool<D> = std::sync::Mutex<Vec<(Box<PairBatch<D>>, Vec<Pending>)>>;

/// A pair batch taken from a [`BatchPool`] for one thread's group of chunks, put back
/// when the group is done. Batches are empty between chunks, so any spare one will do.
struct Lease<'a, D: Dim> {
    item: Option<(Box<PairBatch<D>>, Vec<Pending>)>,
    pool: &'a BatchPool<D>,
}

impl<'a, D: Dim> Lease<'a, D> {
    fn take(pool: &'a BatchPool<D>) -> Self {
        Self {
            item: pool.lock().ok().and_then(|mut v| v.pop()),
            pool,
        }
    }
    /// The batch and its pending list (a new pair when the pool had no spare).
    fn get(&mut self) -> (&mut PairBatch<D>, &mut Vec<Pending>) {
        let (b, p) = self.item.get_or_insert_with(|| {
            (
                Box::new(PairBatch::<D>::default()),
                Vec::with_capacity(LANES),
            )
        });
        (&mut **b, p)
    }
}

impl<D: Dim> Drop for Lease<'_, D> {
    fn drop(&mut self) {
        if let (Some(item), Ok(mut v)) = (self.item.take(), self.pool.lock()) {
            v.push(item);
        }
    }
}

/// The first half of a step for one particle: half kick with the force and torque `f`,
/// `t`, drift, and the predicted end-of-step velocities; returns |x − x_build|². The
/// separate kick–drift pass and the fused closing pass both call it, so a step gives the
/// same bits either way.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn kick_drift<D: Dim>(
    x: &mut D::V,
    v: &mut D::V,
    vp: &mut D::V,
    w: &mut D::A,
    wp: &mut D::A,
    (f, t): (D::V, D::A),
    k: &Kind,
    (x_build, scale): (D::V, f64),
    dt: f64,
) -> f64 {
    let h = 0.5 * dt;
    let a = f * k.inv_mass;
    *v += a * h;
    *x += *v * dt;
    *vp = *v + a * h;
    let al = t * k.inv_inertia;
    *w += al * h;
    *wp = *w + al * h;
    (*x - x_build).norm_sq() * scale
}

/// The factor [`kick_drift`] scales particle i's squared displacement by: its level's
/// entry of [`Sim::level_scale`] (1 without levels).
#[inline(always)]
fn build_scale(levels: &[u8], level_scale: &[f64], i: usize) -> f64 {
    levels.get(i).map_or(1.0, |&l| level_scale[l as usize])
}

fn v3(a: [f64; 3]) -> V3 {
    V3::new(a[0], a[1], a[2])
}

/// A wall within `reach` of the centre `x` at time `t`: the distance and the unit normal in
/// this dimension (in planar scenes the in-plane part of the wall normal; `None` when that
/// part vanishes — the planar constraint takes such a wall).
/// A touching pair waiting in a [`PairBatch`]: where its results go.
struct Pending {
    /// Slot (in the chunk), particles, pair-table entry.
    q: u32,
    i: u32,
    j: u32,
    cp: u32,
    fresh: bool,
}

/// What a chunk's pair pass writes: the slots' states, the chunk's pool, rolling
/// springs and per-particle sums, the cross-chunk buffers and the largest overlap ratio.
struct ChunkOut<'a, D: Dim> {
    params: &'a [ContactParams],
    sc: &'a mut [neighbor::PairSlot],
    pool: &'a mut neighbor::Pool<D>,
    rp: &'a mut [D::A],
    fc: &'a mut [D::V],
    tc: &'a mut [D::A],
    uc: &'a mut [bool],
    cc: &'a mut [f64],
    /// This pass's contact counts of the chunk's particles (`cdt-relative` only).
    rc: &'a mut [u16],
    xc: &'a mut [Vec<CrossOut<D>>],
    worst: (f64, usize),
    lo: usize,
    hi: usize,
    chunk: usize,
    p0: usize,
    any_cdt: bool,
    cdt_relative: bool,
    dt: f64,
}

impl<D: Dim> ChunkOut<'_, D> {
    /// Run the batch's laws on its lanes and sum its outputs in pair order (so the sums
    /// are those of a pair-by-pair loop); empties the batch.
    #[inline(always)]
    fn flush(
        &mut self,
        batch: &mut PairBatch<D>,
        pending: &mut Vec<Pending>,
        pair_model: Option<RollingModel>,
        need_mid: bool,
    ) {
        let (lo, hi, dt) = (self.lo, self.hi, self.dt);
        batch.run(pair_model, need_mid, dt);
        for (k, pd) in pending.iter().enumerate() {
            let cp = &self.params[pd.cp as usize];
            let (i, j, q) = (pd.i as usize, pd.j as usize, pd.q as usize);
            let o = batch.law_out(k);
            let s = &mut self.sc[q];
            let disp = if cp.tangential.is_some() {
                D::from_comps(o.disp)
            } else {
                D::V::zero()
            };
            if pd.fresh {
                s.h = self.pool.alloc(disp);
            } else if cp.tangential.is_some() {
                self.pool.disp[s.h as usize] = disp;
            }
            let mut out = batch.out(k);
            if cp.rolling == RollingModel::Epsd {
                contact::add_epsd(
                    cp,
                    batch.normal(k),
                    batch.w_rel(k),
                    &o,
                    pd.fresh,
                    &mut self.rp[q],
                    dt,
                    &mut out,
                );
            }
            let ov = batch.overlap(k);
            if ov > self.worst.0 {
                self.worst = (ov, self.p0 + q);
            }
            let a = i - lo;
            self.fc[a] += out.f;
            self.tc[a] += out.ti;
            self.uc[a] = true;
            if self.any_cdt {
                self.cc[a] += out.cdt_i;
            }
            if self.cdt_relative {
                self.rc[a] += 1;
            }
            if j < lo || j >= hi {
                self.xc[j / self.chunk].push(CrossOut {
                    f: out.f,
                    tj: out.tj,
                    cdt_j: out.cdt_j,
                    j: j as u32,
                });
            } else {
                let b = j - lo;
                self.fc[b] -= out.f;
                self.tc[b] += out.tj;
                self.uc[b] = true;
                if self.any_cdt {
                    self.cc[b] += out.cdt_j;
                }
                if self.cdt_relative {
                    self.rc[b] += 1;
                }
            }
        }
        batch.clear();
        pending.clear();
    }
}

/// A plane wall at rest (see [`Sim::still_planes`]).
#[derive(Debug, Clone, Copy)]
pub(super) struct StillPlane<D: Dim> {
    point: V3,
    normal: V3,
    unit: Option<D::V>,
}

impl<D: Dim> StillPlane<D> {
    fn of(wall: &WallDef) -> Option<Self> {
        match wall.geom {
            WallGeom::Plane { point, normal } if !wall.moving() => {
                let nv = D::from3([normal.x, normal.y, normal.z]);
                let l = nv.norm();
                Some(Self {
                    point,
                    normal,
                    unit: (l > 1e-9).then(|| nv * (1.0 / l)),
                })
            }
            _ => None,
        }
    }
    /// Whether the centre `x` lies within `reach` of this plane: the test of
    /// [`WallDef::contact_at`] for a plane at rest (the same operations, so the same
    /// answer), without its call and match (the list builds test every particle against
    /// every wall).
    #[inline(always)]
    fn within(&self, x: V3, reach: f64) -> bool {
        (x - self.point).dot(&self.normal) < reach
    }
    /// [`wall_contact`] for this plane (the same operations, so the same bits).
    #[inline(always)]
    fn contact(&self, x: V3, reach: f64) -> Option<(f64, D::V)> {
        let d = (x - self.point).dot(&self.normal);
        if d < reach {
            self.unit.map(|u| (d, u))
        } else {
            None
        }
    }
}

/// Whether the centre `x` lies within `reach` of `wall` at time `t` (what the list builds
/// and insertions ask of every wall): [`StillPlane::within`] for a plane at rest, else
/// [`WallDef::contact_at`].
fn wall_near<D: Dim>(
    wall: &WallDef,
    still: &Option<StillPlane<D>>,
    x: V3,
    t: f64,
    reach: f64,
) -> bool {
    match still {
        Some(plane) => plane.within(x, reach),
        None => wall.contact_at(x, t, reach).is_some(),
    }
}

fn wall_contact<D: Dim>(wall: &WallDef, x: V3, t: f64, reach: f64) -> Option<(f64, D::V)> {
    wall.contact_at(x, t, reach).and_then(|(d, n3)| {
        let nv = D::from3([n3.x, n3.y, n3.z]);
        let l = nv.norm();
        (l > 1e-9).then(|| (d, nv * (1.0 / l)))
    })
}

impl<D: Dim> Sim<D> {
    /// Set up from a validated scene: parameters, walls, initial particles, the feed
    /// schedule. Refuses a time step above the critical one (see [`crate::model::plan`]).
    /// Derives the scene's [`Model`]; [`Sim::with_model`] takes one already derived.
    pub fn new(scene: &Scene) -> Result<Self> {
        Self::with_model(scene, &Model::new(scene)?)
    }

    /// Set up from a validated scene and its [`Model`] (derived once by the caller, so
    /// the engine seam and the simulation read the same pair table and run plan).
    pub fn with_model(scene: &Scene, model: &Model) -> Result<Self> {
        if usize::from(scene.dimension) != D::DIM {
            return Err(Error::Input(format!(
                "dimension = {}: this simulation was built for dimension {}",
                scene.dimension,
                D::DIM
            )));
        }
        let (dt, crit) = (model.plan.dt, model.plan.critical.clone());
        let classes = scene.size_classes();
        let ns = classes.len();
        if ns > usize::from(u16::MAX) {
            return Err(Error::Input(format!(
                "{ns} particle kinds (species and their size classes): the engine holds at most {}",
                u16::MAX
            )));
        }
        let kind_species: Vec<u32> = classes.iter().map(|c| c.species as u32).collect();
        let mut kind_base = vec![0usize; scene.species.len()];
        for (k, c) in classes.iter().enumerate().rev() {
            kind_base[c.species] = k;
        }
        let nw = scene.walls.len();
        let mut params = Vec::with_capacity(ns * ns);
        for i in 0..ns {
            for j in 0..ns {
                let p = model.pairs.species(i, j);
                params.push(ContactParams::from_pair(p, model.pairs.material_of(p)));
            }
        }
        let mut wall_params = Vec::with_capacity(ns * nw);
        for i in 0..ns {
            for w in 0..nw {
                let p = model.pairs.wall(i, w);
                wall_params.push(ContactParams::from_pair(p, model.pairs.material_of(p)));
            }
        }
        let walls: Vec<WallDef> = scene
            .walls
            .iter()
            .map(|w| WallDef {
                geom: WallGeom::from_scene(w),
                velocity: v3(w.velocity()),
                material: scene.material_index(w.material()).unwrap_or(0),
            })
            .collect();
        let pair_model = params
            .first()
            .map(|p| p.rolling)
            .filter(|&m| params.iter().all(|p| p.rolling == m));
        let all = params.iter().chain(wall_params.iter());
        let models: Vec<RollingModel> = all.map(|c| c.rolling).collect();
        let cdt_explicit = models.contains(&RollingModel::CdtExplicit);
        let any_cdt = models.contains(&RollingModel::Cdt) || cdt_explicit;
        let any_epsd = models.contains(&RollingModel::Epsd);
        let cdt_relative = models.contains(&RollingModel::CdtRelative);
        let needs_w_mid = models.contains(&RollingModel::Epsd) || cdt_relative;
        let (d_min, d_max) = scene.diameter_range();
        let skin = scene.run.skin.unwrap_or(0.1) * d_min;
        let max_level = scene.run.skin_max.unwrap_or(DEFAULT_SKIN_MAX).clamp(1, 16) - 1;
        let g3 = v3(scene.gravity);
        let corners = (0..8).map(|c| {
            V3::new(
                if c & 1 == 0 {
                    scene.domain.min[0]
                } else {
                    scene.domain.max[0]
                },
                if c & 2 == 0 {
                    scene.domain.min[1]
                } else {
                    scene.domain.max[1]
                },
                if c & 4 == 0 {
                    scene.domain.min[2]
                } else {
                    scene.domain.max[2]
                },
            )
        });
        let g_dot_low = corners
            .map(|c| g3.dot(&c))
            .fold(f64::NEG_INFINITY, f64::max);
        let plan = feed::plan(scene)?;
        let tank = scene.feed.as_ref().and_then(|f| {
            f.tank.map(|t| {
                let dc = scene
                    .species_by_name(&f.coarse)
                    .map(|s| s.diameter)
                    .unwrap_or(d_max);
                (t, dc)
            })
        });
        let moving_walls = walls.iter().any(|w| w.moving());
        // One kind per size class, with the pair table's mass (density × the class's
        // sphere volume; for a monodisperse species `Species::volume`, as before).
        let kinds: Vec<Kind> = classes
            .iter()
            .zip(&model.pairs.species_mass)
            .map(|(c, &m)| Kind::new::<D>(0.5 * c.diameter, m))
            .collect();
        let mut sim = Sim {
            scene: scene.clone(),
            p: Particles::new(any_cdt, kinds),
            pairs: PairList::default(),
            params,
            wall_params,
            still_planes: walls.iter().map(StillPlane::of).collect(),
            walls,
            ns,
            kind_species,
            kind_base,
            gravity: D::from3(scene.gravity),
            g3,
            g_dot_low,
            dt,
            time: 0.0,
            steps: 0,
            particle_steps: 0,
            skin,
            max_level,
            level_scale: (0..=max_level)
                .map(|l| {
                    let k = f64::from(1 + u32::from(l));
                    if l == 0 { 1.0 } else { (1.0 + 1e-12) / (k * k) }
                })
                .collect(),
            cell_min: d_max + skin,
            plane_y: scene.plane_y(),
            any_cdt,
            any_epsd,
            cdt_explicit,
            needs_w_mid,
            cdt_relative,
            roll_share: Vec::new(),
            roll_count: Vec::new(),
            roll_valid: false,
            pair_model,
            moving_walls,
            wall_disp_at_build: 0.0,
            feed: plan.insertions,
            feed_next: 0,
            pending: Vec::new(),
            inserted: 0,
            feed_postponed: plan.postponed,
            feed_dropped: plan.dropped,
            insert_retries: 0,
            insert_dropped: 0,
            tank,
            tank_offset: 0.0,
            next_id: 0,
            removed: 0,
            rebuilds: 0,
            energy_in: 0.0,
            last_good: Frame::new(0.0),
            crit,
            predrift: None,
            batches: Default::default(),
            timers: Timers::default(),
        };
        sim.p.reserve_exact(scene.particles.len());
        for ip in &scene.particles {
            let s = scene
                .species_index(&ip.species)
                .ok_or_else(|| Error::Input(format!("particles: no species \"{}\"", ip.species)))?;
            // (validation refuses initial particles of a polydisperse species)
            let np = sim.new_particle(sim.kind_base[s], ip.position, ip.velocity, ip.omega)?;
            sim.energy_in += sim.energy_of(&np);
            sim.p.push(np);
        }
        sim.rebuild();
        sim.compute_forces(false, false)?;
        sim.last_good = sim.frame();
        Ok(sim)
    }

    fn new_particle(
        &mut self,
        s: usize,
        pos: [f64; 3],
        vel: [f64; 3],
        omega: [f64; 3],
    ) -> Result<NewParticle<D>> {
        let (radius, mass) = self.species_props(s)?;
        let id = u32::try_from(self.next_id).map_err(|_| {
            Error::Input(format!(
                "particle {}: the engine numbers at most {} particles in one run",
                self.next_id,
                u64::from(u32::MAX) + 1
            ))
        })?;
        self.next_id += 1;
        Ok(NewParticle {
            id,
            species: s as u16,
            radius,
            mass,
            pos: D::from3(pos),
            vel: D::from3(vel),
            omega: D::ang_from3(omega),
        })
    }

    /// Radius and mass of a particle of species `s` (also used by a checkpoint's restore,
    /// which recomputes them rather than storing them: the same bits either way).
    pub(super) fn species_props(&self, s: usize) -> Result<(f64, f64)> {
        let k = self.p.kinds.get(s).ok_or_else(|| {
            Error::Input(format!(
                "species index {s}: the scene has {} species",
                self.p.kinds.len()
            ))
        })?;
        Ok((k.radius, k.mass))
    }

    fn energy_of(&self, p: &NewParticle<D>) -> f64 {
        let x = v3(D::to3(p.pos, self.plane_y));
        0.5 * p.mass * p.vel.norm_sq()
            + 0.5 * D::inertia(p.mass, p.radius) * p.omega.norm_sq()
            + p.mass * (self.g_dot_low - self.g3.dot(&x))
    }

    pub fn time(&self) -> f64 {
        self.time
    }
    pub fn dt(&self) -> f64 {
        self.dt
    }
    pub fn steps(&self) -> u64 {
        self.steps
    }
    pub fn particle_steps(&self) -> u64 {
        self.particle_steps
    }
    pub fn len(&self) -> usize {
        self.p.len()
    }
    pub fn is_empty(&self) -> bool {
        self.p.is_empty()
    }
    pub fn scene(&self) -> &Scene {
        &self.scene
    }
    pub fn critical_steps(&self) -> &CriticalSteps {
        &self.crit
    }
    pub fn removed(&self) -> usize {
        self.removed
    }
    pub fn rebuilds(&self) -> u64 {
        self.rebuilds
    }
    pub fn tank_offset(&self) -> f64 {
        self.tank_offset
    }
    /// The last frame that passed the instability checks.
    pub fn last_good(&self) -> &Frame {
        &self.last_good
    }
    /// Contact parameters of species `a` with species `b`.
    pub fn contact_params(&self, a: usize, b: usize) -> &ContactParams {
        &self.params[a * self.ns + b]
    }
    /// Contact parameters of species `a` with wall `w`.
    pub fn wall_params(&self, a: usize, w: usize) -> &ContactParams {
        &self.wall_params[a * self.walls.len() + w]
    }
    /// Feed statistics: (scheduled, inserted so far, postponed in the schedule, dropped in
    /// the schedule, insertion retries for overlap, dropped at insertion).
    pub fn feed_stats(&self) -> (usize, usize, usize, usize, u64, usize) {
        (
            self.feed.len(),
            self.inserted,
            self.feed_postponed,
            self.feed_dropped,
            self.insert_retries,
            self.insert_dropped,
        )
    }

    /// Bytes of particle and pair state, per particle.
    pub fn bytes_per_particle(&self) -> f64 {
        (self.p.bytes() + self.pairs.bytes() + self.cap_share_bytes()) as f64
            / self.p.len().max(1) as f64
    }

    /// The `cdt-relative` cap shares and contact counts ([`Sim::roll_share`]).
    fn cap_share_bytes(&self) -> usize {
        self.roll_share.capacity() * std::mem::size_of::<f32>()
            + self.roll_count.capacity() * std::mem::size_of::<u16>()
    }

    /// [`Sim::bytes_per_particle`] by part: the particle arrays, then
    /// [`PairList::bytes_parts`].
    pub fn bytes_per_particle_parts(&self) -> Vec<(&'static str, f64)> {
        let n = self.p.len().max(1) as f64;
        let mut v = vec![("particles", self.p.bytes() as f64 / n)];
        v.extend(
            self.pairs
                .bytes_parts()
                .iter()
                .map(|&(k, b)| (k, b as f64 / n)),
        );
        v.push(("cap_shares", self.cap_share_bytes() as f64 / n));
        v
    }

    /// The contacts the neighbour lists miss, by brute force over every pair of particles
    /// and every particle and wall (O(N²), for tests): each overlapping pair that has no
    /// list entry, and each wall a particle touches without a wall entry, as "i j" or
    /// "i wall w". Empty when the lists hold every contact, as they must between steps.
    #[doc(hidden)]
    pub fn unlisted_contacts(&self) -> Vec<String> {
        let n = self.p.len();
        let fs = &self.pairs.first_start;
        let mut listed = std::collections::HashSet::new();
        for i in 0..n {
            for s in &self.pairs.slots[fs[i] as usize..fs[i + 1] as usize] {
                let j = s.j as usize;
                listed.insert((i.min(j), i.max(j)));
            }
        }
        let mut missed = Vec::new();
        for i in 0..n {
            for j in i + 1..n {
                let c = self.p.radius(i) + self.p.radius(j);
                if (self.p.pos[i] - self.p.pos[j]).norm_sq() < c * c && !listed.contains(&(i, j)) {
                    missed.push(format!("{} {}", self.p.id[i], self.p.id[j]));
                }
            }
            let ws = &self.pairs.wall_start;
            let mine = &self.pairs.walls[ws[i] as usize..ws[i + 1] as usize];
            let x = v3(D::to3(self.p.pos[i], self.plane_y));
            let r = self.p.radius(i);
            for (w, wall) in self.walls.iter().enumerate() {
                let touches = wall_contact::<D>(wall, x, self.time, r).is_some_and(|(d, _)| d < r);
                if touches && !mine.iter().any(|s| s.w as usize == w) {
                    missed.push(format!("{} wall {w}", self.p.id[i]));
                }
            }
        }
        missed
    }

    /// Pairs in the neighbour list.
    pub fn pair_count(&self) -> usize {
        self.pairs.slots.len()
    }

    /// Pairs of the neighbour list in contact at the last force evaluation.
    pub fn touching_count(&self) -> usize {
        self.pairs
            .slots
            .iter()
            .filter(|s| s.h != neighbor::FREE)
            .count()
    }

    /// Kinetic energy (translational + rotational), J; summed in index order.
    pub fn kinetic_energy(&self) -> f64 {
        debug_assert!(self.predrift.is_none(), "particles read mid-step");
        let p = &self.p;
        let mut e = 0.0;
        for i in 0..p.len() {
            let k = p.kind(i);
            e += 0.5 * k.mass * p.vel[i].norm_sq() + 0.5 * k.inertia * p.omega[i].norm_sq();
        }
        e
    }

    /// Kinetic + gravitational energy (reference: the domain's lowest corner), J.
    pub fn mechanical_energy(&self) -> f64 {
        debug_assert!(self.predrift.is_none(), "particles read mid-step");
        let p = &self.p;
        let mut e = self.kinetic_energy();
        for i in 0..p.len() {
            let x = v3(D::to3(p.pos[i], self.plane_y));
            e += p.kind(i).mass * (self.g_dot_low - self.g3.dot(&x));
        }
        e
    }

    /// One particle by id, in scene coordinates.
    pub fn particle(&self, id: u64) -> Option<Particle> {
        debug_assert!(self.predrift.is_none(), "particles read mid-step");
        let i = self.p.id.iter().position(|&x| u64::from(x) == id)?;
        Some(self.particle_at(i))
    }

    fn particle_at(&self, i: usize) -> Particle {
        let p = &self.p;
        Particle {
            id: u64::from(p.id[i]),
            species: self.kind_species[p.species[i] as usize],
            radius: p.radius(i),
            position: D::to3(p.pos[i], self.plane_y),
            velocity: D::to3(p.vel[i], 0.0),
            omega: Some(D::ang_to3(p.omega[i])),
        }
    }

    /// The current state as a Frame (sorted by id).
    pub fn frame(&self) -> Frame {
        debug_assert!(self.predrift.is_none(), "particles read mid-step");
        let mut f = Frame::new(self.time);
        f.particles = (0..self.p.len()).map(|i| self.particle_at(i)).collect();
        f.sort_by_id();
        f
    }

    /// Advance until `t` (whole steps; stops at the first step reaching t).
    pub fn run_until(&mut self, t: f64) -> Result<()> {
        while self.time + 0.5 * self.dt < t {
            let next_follows = self.time_after_step() + 0.5 * self.dt < t;
            self.step_then(next_follows)?;
        }
        Ok(())
    }

    /// `n` steps, each but the last running the next one's kick–drift in its closing pass
    /// ([`Sim::step_then`]).
    pub fn run_steps(&mut self, n: u64) -> Result<()> {
        for k in 0..n {
            self.step_then(k + 1 < n)?;
        }
        Ok(())
    }

    /// One time step.
    pub fn step(&mut self) -> Result<()> {
        self.step_then(false)
    }

    /// The time after the coming step (what [`Sim::step`] sets).
    pub fn time_after_step(&self) -> f64 {
        (self.steps + 1) as f64 * self.dt
    }

    /// One time step; with `next_follows` (the caller steps again before it reads any
    /// particle state) its closing pass also runs the next step's kick–drift, so that a
    /// step sweeps the particle arrays once less and, on several threads, joins once less
    /// (same bits). Ignored on a step that ends with the energy check.
    pub fn step_then(&mut self, next_follows: bool) -> Result<()> {
        let t0 = Instant::now();
        // 1. Kick–drift, prediction; largest displacement since the build.
        let max_disp2 = match self.predrift.take() {
            Some(d2) => d2,
            None => self.kick_drift_pass(),
        };
        self.time = self.time_after_step();
        let t1 = Instant::now();
        self.timers.integrate += t1 - t0;

        // 2. Neighbour list (before the feed: an inserted particle finds its neighbours in
        //    the current build's cells, valid while every particle is within its
        //    allowance).
        let wall_disp = self.max_wall_speed() * self.time - self.wall_disp_at_build;
        // (with allowance levels, md is the largest displacement in units of each
        // particle's own allowance, scaled to skin/2; see `level_scale`)
        let md = max_disp2.sqrt();
        if 2.0 * md > self.skin || md + wall_disp > 0.5 * self.skin {
            self.rebuild();
        }
        let t2 = Instant::now();
        self.timers.neighbor += t2 - t1;

        // 3. Feed.
        self.insert_due()?;
        self.timers.feed += t2.elapsed();

        // 4. Forces, and (in the same pass over each chunk) 5. the closing kick, and with
        //    `next_follows` the next step's kick–drift.
        let fuse = next_follows && !(self.steps + 1).is_multiple_of(CHECK_EVERY);
        let (bad, d2) = self.compute_forces(true, fuse)?;
        if fuse && bad == usize::MAX {
            self.predrift = Some(d2);
        }
        self.steps += 1;
        self.particle_steps += self.p.len() as u64;
        let t5 = Instant::now();
        if bad != usize::MAX {
            return Err(Error::Run(format!(
                "unstable at t = {:.6e} s (step {}): particle {} (species \"{}\") has a non-finite position or velocity; the time step {:e} s is probably too large (critical {:e} s)",
                self.time,
                self.steps,
                self.p.id[bad],
                self.species_name(bad),
                self.dt,
                self.crit.critical()
            )));
        }
        if self.steps.is_multiple_of(CHECK_EVERY) {
            self.check()?;
        }
        self.timers.checks += t5.elapsed();
        Ok(())
    }

    /// The kick–drift pass of a step (see [`kick_drift`]); returns max |x − x_build|².
    fn kick_drift_pass(&mut self) -> f64 {
        let dt = self.dt;
        let Particles {
            pos,
            vel,
            omega,
            vpred,
            wpred,
            force,
            torque,
            species,
            kinds,
            pos_at_build,
            ..
        } = &mut self.p;
        let (species, kinds) = (&*species, &*kinds);
        let scale_of = |i: usize| build_scale(&self.pairs.levels, &self.level_scale, i);
        // the chunks of the force pass, on the same threads (see `team`)
        let n = pos.len();
        let chunk = self.pairs.chunk.max(1);
        let bounds = self.pairs.thread_bounds(n, rayon::current_num_threads());
        let items: Vec<_> = pos
            .chunks_mut(chunk)
            .zip(vel.chunks_mut(chunk))
            .zip(vpred.chunks_mut(chunk))
            .zip(omega.chunks_mut(chunk).zip(wpred.chunks_mut(chunk)))
            .collect();
        team::run(
            items,
            &bounds,
            || (),
            |_, c, (((xc, vc), vpc), (wc, wpc))| {
                let mut d2 = 0.0f64;
                for (a, x) in xc.iter_mut().enumerate() {
                    let i = c * chunk + a;
                    let k = &kinds[species[i] as usize];
                    d2 = d2.max(kick_drift::<D>(
                        x,
                        &mut vc[a],
                        &mut vpc[a],
                        &mut wc[a],
                        &mut wpc[a],
                        (force[i], torque[i]),
                        k,
                        (pos_at_build[i], scale_of(i)),
                        dt,
                    ));
                }
                d2
            },
        )
        .into_iter()
        .fold(0.0, f64::max)
    }

    /// The material of particle `i`'s species.
    fn material_of(&self, i: usize) -> &str {
        &self.scene.species[self.kind_species[self.p.species[i] as usize] as usize].material
    }

    /// Why a contact passed the overlap limit: a time step above the critical one (forced);
    /// otherwise from how fast its bodies approach now (`approach`, m/s, positive when
    /// closing; `r` the smaller radius): an overlap built in a few steps comes from a time
    /// step too long for the approach; one built over many steps is resolved by the step
    /// and is the Hertz overlap of that stiffness under that load or impact (at report
    /// scale with E = 1e7 Pa: a fine particle squeezed between a coarse one and a wall
    /// deep in the heap), which a shorter step does not change. A non-finite speed is
    /// blamed on the step.
    fn overlap_cause(
        &self,
        overlap: f64,
        (subject, approach): (&str, f64),
        r: f64,
        materials: &[&str],
    ) -> String {
        if self.dt > self.crit.critical() {
            return format!(
                "the time step {:e} s is above the critical one, {:e} s (forced): reduce it",
                self.dt,
                self.crit.critical()
            );
        }
        let per_step = approach.max(0.0) * self.dt / r;
        let speed = format!(
            "{subject} at {:.3e} m/s, {:.2} % of the radius a step",
            approach,
            100.0 * per_step
        );
        if !per_step.is_finite() || per_step * SQUEEZE_STEPS >= overlap {
            return format!(
                "{speed}: reduce the time step {:e} s (critical {:e} s)",
                self.dt,
                self.crit.critical()
            );
        }
        let mut moduli: Vec<String> = Vec::new();
        for m in materials {
            let e = self
                .scene
                .materials
                .iter()
                .find(|x| x.name == *m)
                .map_or(f64::NAN, |x| x.youngs());
            let s = format!("\"{m}\" E = {e:e} Pa");
            if !moduli.contains(&s) {
                moduli.push(s);
            }
        }
        format!(
            "{speed}, so the overlap built up over more than {SQUEEZE_STEPS:.0} steps and the time step resolves it: it is the overlap that contacts of this stiffness ({}) reach under this load or impact. A stiffer material (a larger youngs_modulus) keeps it smaller; a shorter time step would not (now {:e} s, critical {:e} s)",
            moduli.join(", "),
            self.dt,
            self.crit.critical()
        )
    }

    fn species_name(&self, i: usize) -> &str {
        &self.scene.species[self.kind_species[self.p.species[i] as usize] as usize].name
    }

    fn max_wall_speed(&self) -> f64 {
        self.walls
            .iter()
            .map(|w| w.velocity.norm())
            .fold(0.0, f64::max)
    }

    /// The energy check; on success the current state becomes the last good frame.
    pub fn check(&mut self) -> Result<()> {
        if !self.moving_walls && !self.p.is_empty() {
            let e = self.mechanical_energy();
            if e > 1.05 * self.energy_in + 1e-15 {
                let p = &self.p;
                let mut worst = 0;
                let mut wk = -1.0;
                for i in 0..p.len() {
                    let kd = p.kind(i);
                    let k = 0.5 * kd.mass * p.vel[i].norm_sq()
                        + 0.5 * kd.inertia * p.omega[i].norm_sq();
                    if k > wk {
                        wk = k;
                        worst = i;
                    }
                }
                return Err(Error::Run(format!(
                    "unstable at t = {:.6e} s (step {}): mechanical energy {:e} J exceeds the {:e} J the particles brought in; particle {} (species \"{}\") has the most kinetic energy ({:e} J); reduce the time step {:e} s (critical {:e} s)",
                    self.time,
                    self.steps,
                    e,
                    self.energy_in,
                    p.id[worst],
                    self.species_name(worst),
                    wk,
                    self.dt,
                    self.crit.critical()
                )));
            }
        }
        self.last_good = self.frame();
        Ok(())
    }

    /// Insert every scheduled particle that is due, and retry those that were blocked.
    /// Returns whether any was inserted.
    ///
    /// A particle whose place is taken (by a particle or a wall) waits at the feed region
    /// and is tried again at the next step at its feed position and velocity (not along a
    /// free-fall path from its scheduled time, which after a while lies inside the heap or
    /// below the floor); later particles are not held up by it. It is dropped (counted in
    /// `feed_dropped_at_insertion`) when still blocked [`RETRY_LIMIT`] after its time.
    /// Inserted particles join the pair list without a rebuild
    /// ([`PairList::append_particle`]).
    fn insert_due(&mut self) -> Result<bool> {
        let t = self.time;
        let due = |sim: &Self| {
            sim.feed_next < sim.feed.len() && sim.feed[sim.feed_next].time <= t + 1e-12 * t
        };
        if !due(self) && self.pending.is_empty() {
            return Ok(false);
        }
        if let Some((tank, dc)) = self.tank {
            self.update_tank(tank, dc);
        }
        let mut queue: Vec<(usize, bool)> = std::mem::take(&mut self.pending)
            .into_iter()
            .map(|k| (k, true))
            .collect();
        while due(self) {
            queue.push((self.feed_next, false));
            self.feed_next += 1;
        }
        let g = self.scene.gravity;
        let mut any = false;
        for (k, retry) in queue {
            let ins = self.feed[k];
            // First try: free flight from the scheduled time to now (less than a step).
            let s = if retry { 0.0 } else { t - ins.time };
            let mut pos = [0.0; 3];
            let mut vel = [0.0; 3];
            for c in 0..3 {
                pos[c] = ins.position[c] + ins.velocity[c] * s + 0.5 * g[c] * s * s;
                vel[c] = ins.velocity[c] + g[c] * s;
            }
            pos[2] += self.tank_offset;
            let kind = self.kind_base[ins.species] + ins.class;
            let r = self.p.kinds[kind].radius;
            if self.place_taken(D::from3(pos), r) {
                self.insert_retries += 1;
                if t - ins.time > RETRY_LIMIT {
                    self.insert_dropped += 1;
                } else {
                    self.pending.push(k);
                }
                continue;
            }
            let np = self.new_particle(kind, pos, vel, [0.0; 3])?;
            self.energy_in += self.energy_of(&np);
            self.p.push(np);
            let x = v3(pos);
            let level = self.level_of(D::from3(vel));
            let h = self.allow(&[]).of_level(level);
            let reach = r + (h + h);
            let walls_of: Vec<u32> = (0..self.walls.len())
                .filter(|&w| wall_near(&self.walls[w], &self.still_planes[w], x, t, reach))
                .map(|w| w as u32)
                .collect();
            self.pairs.append_particle(
                &self.p.pos,
                self.p.radii(),
                (0.5 * self.skin, self.max_level),
                level,
                &walls_of,
            );
            self.inserted += 1;
            any = true;
        }
        if any {
            self.pairs.index_cross();
        }
        Ok(any)
    }

    /// Whether a sphere of radius `r` at `x` would overlap a particle or a wall.
    fn place_taken(&self, x: D::V, r: f64) -> bool {
        let p = &self.p;
        let mut hit = false;
        neighbor::near_particles::<D>(self.pairs.search.as_ref(), &p.pos, x, p.len(), |j| {
            let c = r + p.radius(j);
            hit |= (p.pos[j] - x).norm_sq() < c * c;
        });
        if hit {
            return true;
        }
        let x3 = v3(D::to3(x, self.plane_y));
        self.walls
            .iter()
            .any(|w| wall_contact::<D>(w, x3, self.time, r).is_some_and(|(d, _)| d < r))
    }

    /// Move the feed region up so its bottom stays clearance_min..clearance_max coarse
    /// diameters above the heap top under it: the highest particle within the region's
    /// horizontal footprint that is in contact *and* slower than √(g d_c). The speed
    /// filter matters: a falling particle that hits another in mid-air is "in contact"
    /// for a few steps, and counting it lifted the tank far above the heap (and, in a
    /// short domain, out of it) — the same rest-speed rule the heap analysis uses.
    fn update_tank(&mut self, tank: Tank, dc: f64) {
        let Some(f) = &self.scene.feed else { return };
        let reg = f.region;
        let planar = D::DIM == 2;
        let p = &self.p;
        let g = self.scene.gravity;
        let v_rest_sq = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt() * dc;
        let mut top = f64::NEG_INFINITY;
        for i in 0..p.len() {
            if !p.touched[i] || p.vel[i].norm_sq() > v_rest_sq {
                continue;
            }
            let x = D::to3(p.pos[i], self.plane_y);
            let inside = x[0] >= reg.min[0]
                && x[0] <= reg.max[0]
                && (planar || (x[1] >= reg.min[1] && x[1] <= reg.max[1]));
            if inside {
                top = top.max(x[2] + p.radius(i));
            }
        }
        if top.is_finite() {
            let bottom = reg.min[2] + self.tank_offset;
            if bottom - top < tank.clearance_min * dc {
                self.tank_offset = top + tank.clearance_max * dc - reg.min[2];
            }
        }
    }

    /// The allowance level of a particle moving at `v` at a list build: the level whose
    /// allowance covers [`SKIN_FLIGHT_STEPS`] steps of flight at that speed, at most
    /// `max_level` (0 without levels).
    fn level_of(&self, v: D::V) -> u8 {
        if self.max_level == 0 {
            return 0;
        }
        let flight = v.norm_sq().sqrt() * self.dt * SKIN_FLIGHT_STEPS;
        let l = (flight / (0.5 * self.skin)).floor();
        if l >= f64::from(self.max_level) {
            self.max_level
        } else if l >= 1.0 {
            l as u8
        } else {
            0
        }
    }

    /// The allowances of particles at `levels` (empty: all skin/2), with this scene's
    /// skin and largest level.
    pub(super) fn allow<'a>(&self, levels: &'a [u8]) -> neighbor::Allowance<'a> {
        neighbor::Allowance {
            half: 0.5 * self.skin,
            levels,
            max_level: self.max_level,
        }
    }

    /// Rebuild: remove particles outside the domain, sort by cell, rebuild the pair and
    /// wall lists carrying contact state over by the particles' old indices.
    fn rebuild(&mut self) {
        self.rebuilds += 1;
        self.roll_valid = false;
        let n_old = self.p.len();
        // Remove particles outside the domain.
        let dom = self.scene.domain;
        let keep: Vec<u32> = (0..n_old)
            .filter(|&i| dom.contains(D::to3(self.p.pos[i], self.plane_y)))
            .map(|i| i as u32)
            .collect();
        let mut old_of_new: Vec<u32> = if keep.len() < n_old {
            let mut gone = vec![true; n_old];
            for &k in &keep {
                gone[k as usize] = false;
            }
            for (i, g) in gone.iter().enumerate() {
                if *g {
                    let np = NewParticle::<D> {
                        id: 0,
                        species: 0,
                        radius: self.p.radius(i),
                        mass: self.p.kind(i).mass,
                        pos: self.p.pos[i],
                        vel: self.p.vel[i],
                        omega: self.p.omega[i],
                    };
                    self.energy_in -= self.energy_of(&np);
                }
            }
            self.removed += n_old - keep.len();
            self.p.permute(&keep);
            keep
        } else {
            (0..n_old as u32).collect()
        };
        let grid = Grid::new::<D>(&self.p.pos, self.cell_min);
        let perm = neighbor::sort_by_cell::<D>(&grid, &self.p.pos);
        self.p.permute(&perm);
        old_of_new = perm.iter().map(|&k| old_of_new[k as usize]).collect();
        let old = std::mem::take(&mut self.pairs);
        let old_has = old.first_start.len() == n_old + 1;
        // The old slot of pair (oi, oj) and its row, in either order (true: stored as
        // (oj, oi)).
        let find = |oi: usize, oj: usize| -> Option<(usize, usize, bool)> {
            let slot = |a: usize, b: usize| {
                let lo = old.first_start[a] as usize;
                old.slots[lo..old.first_start[a + 1] as usize]
                    .iter()
                    .position(|s| s.j as usize == b)
                    .map(|k| lo + k)
            };
            if !old_has {
                return None;
            }
            slot(oi, oj)
                .map(|k| (oi, k, false))
                .or_else(|| slot(oj, oi).map(|k| (oj, k, true)))
        };
        let old_of = |i: usize, j: usize| find(old_of_new[i] as usize, old_of_new[j] as usize);
        // Where the state of new pair (i, j) is: its old slot k, with bit 31 set when the
        // old list stored it as (j, i); NONE when the old pair was not touching (no
        // state: its spring and its `epsd` torque are zero) or not listed.
        const FLIP: u32 = 1 << 31;
        let keep_state = |i: usize, j: usize| match old_of(i, j) {
            Some((_, k, flip)) if old.slots[k].h != neighbor::FREE => {
                debug_assert!(k < FLIP as usize);
                k as u32 | if flip { FLIP } else { 0 }
            }
            _ => neighbor::NONE,
        };
        let old_row = |i: usize, j: usize, src: u32| {
            let (k, flip) = ((src & !FLIP) as usize, src & FLIP != 0);
            let a = old_of_new[if flip { j } else { i }] as usize;
            (a, k, flip)
        };
        let disp = |i: usize, j: usize, src: u32| {
            let (a, k, flip) = old_row(i, j, src);
            let s = old.state_at(a, k);
            if flip { s.flipped() } else { s }.disp
        };
        let keep_roll = |i: usize, j: usize, src: u32| {
            if src == neighbor::NONE || !old.with_roll {
                return D::A::zero();
            }
            let (_, k, flip) = old_row(i, j, src);
            if flip { -old.roll[k] } else { old.roll[k] }
        };
        // Allowance levels from the particles' speeds (none without levels).
        let levels: Vec<u8> = if self.max_level > 0 {
            self.p.vel.iter().map(|&v| self.level_of(v)).collect()
        } else {
            Vec::new()
        };
        let allow = self.allow(&levels);
        let mut list = neighbor::build_pairs::<D>(
            grid,
            &self.p.pos,
            self.p.radii(),
            allow,
            keep_state,
            disp,
            self.any_epsd
                .then_some(&keep_roll as &dyn Fn(usize, usize, u32) -> D::A),
        );
        // Wall lists: the walls each particle may reach before the next rebuild.
        let walls = &self.walls;
        let t = self.time;
        let plane_y = self.plane_y;
        let wall_reach = |i: usize| {
            let h = allow.of(i);
            h + h
        };
        // The old wall slot of (oi, w).
        let old_wall = |oi: usize, w: u32| -> Option<usize> {
            if !old_has || old.wall_start.len() != n_old + 1 {
                return None;
            }
            let lo = old.wall_start[oi] as usize;
            old.walls[lo..old.wall_start[oi + 1] as usize]
                .iter()
                .position(|s| s.w == w)
                .map(|k| lo + k)
        };
        let (pos, radius) = (&self.p.pos, self.p.radii());
        let still_planes = &self.still_planes;
        let (wall_full, wall_start) = neighbor::build_rows(self.p.len(), |i, out| {
            let x = v3(D::to3(pos[i], plane_y));
            let oi = old_of_new[i] as usize;
            for (w, wall) in walls.iter().enumerate() {
                if wall_near(wall, &still_planes[w], x, t, radius.get(i) + wall_reach(i)) {
                    // The old entry k, when it holds a state (touching).
                    let src = old_wall(oi, w as u32)
                        .filter(|&k| old.walls[k].h != neighbor::FREE)
                        .map_or(neighbor::NONE, |k| k as u32);
                    out.push(neighbor::Kept { x: w as u32, src });
                }
            }
        });
        list.set_walls_kept(wall_full, wall_start, |i, e| {
            old.wall_state_at(old_of_new[i] as usize, e.src as usize)
                .disp
        });
        if self.any_epsd {
            let mut r = Vec::with_capacity(list.walls.len());
            for (i, &oi) in old_of_new.iter().enumerate() {
                let lo = list.wall_start[i] as usize;
                for s in &list.walls[lo..list.wall_start[i + 1] as usize] {
                    r.push(
                        old_wall(oi as usize, s.w)
                            .filter(|_| old.with_roll)
                            .map(|k| old.wall_roll[k])
                            .unwrap_or(D::A::zero()),
                    );
                }
            }
            list.wall_roll = r;
        }
        // The cross-chunk buffers are scratch: keep the old ones (their allocations) when
        // the chunks are the same, each trimmed to what the last step used and 1/16 more,
        // so that capacities follow the pour instead of its history.
        let mut old = old;
        if old.cross.len() == list.cross.len() {
            for b in &mut old.cross {
                let want = b.len() + b.len() / 16;
                b.clear();
                b.shrink_to(want);
            }
            list.cross = old.cross;
        }
        self.pairs = list;
        self.p.pos_at_build.copy_from_slice(&self.p.pos);
        self.wall_disp_at_build = self.max_wall_speed() * self.time;
    }

    /// The force pass, one chunk of particles per task (see [`crate::dem::neighbor`]):
    /// gravity, the chunk's pairs in pair order, its wall contacts; then per particle the
    /// contributions of pairs from other chunks (in pair order), the CDT torque and, with
    /// `kick`, the closing half kick of the step (one pass per chunk for all three, so a
    /// small pour's step has two synchronisations less), and with `drift` (after `kick`)
    /// the next step's [`kick_drift`]. Returns the first particle whose position or
    /// kicked velocity is not finite (`usize::MAX`: none) and, with `drift`,
    /// max |x − x_build|² (else 0).
    fn compute_forces(&mut self, kick: bool, drift: bool) -> Result<(usize, f64)> {
        let t0 = Instant::now();
        let dt = self.dt;
        let ns = self.ns;
        let need_mid = self.needs_w_mid;
        let pair_model = self.pair_model;
        let any_cdt = self.any_cdt;
        let cdt_explicit = self.cdt_explicit;
        let gravity = self.gravity;
        let time = self.time;
        let plane_y = self.plane_y;
        let n = self.p.len();
        let bounds = self.pairs.thread_bounds(n, rayon::current_num_threads());
        let cdt_relative = self.cdt_relative;
        if cdt_relative {
            if !(self.roll_valid && self.roll_share.len() == n) {
                contact_shares(&self.pairs, n, &mut self.roll_count, &mut self.roll_share);
            }
            debug_assert!({
                let (mut c, mut sh) = (Vec::new(), Vec::new());
                contact_shares(&self.pairs, n, &mut c, &mut sh);
                sh == self.roll_share
            });
            self.roll_count.clear();
            self.roll_count.resize(n, 0);
        }
        let roll_share = &self.roll_share;
        let (worst, worst_wall) = {
            let params = &self.params;
            let wall_params = &self.wall_params;
            let walls = &self.walls;
            let still_planes = &self.still_planes;
            let nw = walls.len();
            let PairList {
                slots,
                pools,
                first_start,
                chunk,
                cross,
                walls: wall_slots,
                wall_start,
                with_roll,
                roll,
                wall_roll,
                ..
            } = &mut self.pairs;
            let with_roll = *with_roll;
            let chunk = (*chunk).max(1);
            let nchunks = n.div_ceil(chunk);
            let first_start = &*first_start;
            let ends = |v: &[u32]| -> Vec<usize> {
                (1..=nchunks)
                    .map(|c| v[(c * chunk).min(n)] as usize)
                    .collect()
            };
            let slot_parts = neighbor::split_parts(slots, ends(first_start).into_iter());
            let wall_parts = neighbor::split_parts(wall_slots, ends(wall_start).into_iter());
            let roll_parts_p = parts_or_empty(with_roll, roll, ends(first_start), nchunks);
            let roll_parts_w = parts_or_empty(with_roll, wall_roll, ends(wall_start), nchunks);
            let wall_start = &*wall_start;
            debug_assert_eq!(cross.len(), nchunks * nchunks);
            let Particles {
                pos,
                vel,
                omega,
                vpred,
                wpred,
                force,
                torque,
                kinds,
                species,
                touched,
                cdt,
                ..
            } = &mut self.p;
            // the chunks' particle ranges, for the per-particle sums
            let particle_ends: Vec<usize> = (1..=nchunks).map(|c| (c * chunk).min(n)).collect();
            let cdt_parts = parts_or_empty(any_cdt, cdt, particle_ends.clone(), nchunks);
            let count_parts =
                parts_or_empty(cdt_relative, &mut self.roll_count, particle_ends, nchunks);
            let (pos, vel, omega, vpred, wpred) = (&*pos, &*vel, &*omega, &*vpred, &*wpred);
            let (kinds, species) = (&*kinds, &*species);
            let batches = &self.batches;
            let items: Vec<_> = force
                .chunks_mut(chunk)
                .zip(torque.chunks_mut(chunk))
                .zip(touched.chunks_mut(chunk))
                .zip(slot_parts)
                .zip(wall_parts)
                .zip(cross.chunks_mut(nchunks.max(1)).zip(pools.iter_mut()))
                .zip(cdt_parts.into_iter().zip(count_parts))
                .zip(roll_parts_p.into_iter().zip(roll_parts_w))
                .collect();
            // One batch per thread, reused chunk after chunk and step after step (it is
            // empty after every chunk; lanes past its length are never read).
            let results: Vec<((f64, usize), (f64, usize))> = team::run(
                items,
                &bounds,
                || Lease::take(batches),
                |lease, c, (((((((fc, tc), uc), sc), wc), (xc, pool)), (cc, rc)), (rp, rw))| {
                    let (batch, pending) = lease.get();
                    let lo = c * chunk;
                    let hi = lo + fc.len();
                    let p0 = first_start[lo] as usize;
                    let w0 = wall_start[lo] as usize;
                    // The rolling spring of a scene without `epsd` (never read).
                    let mut no_roll = D::A::zero();
                    for (k, f) in fc.iter_mut().enumerate() {
                        *f = gravity * kinds[species[lo + k] as usize].mass;
                    }
                    tc.fill(D::A::zero());
                    uc.fill(false);
                    cc.fill(0.0);
                    xc.iter_mut().for_each(Vec::clear);
                    // Touching pairs are gathered into a batch and their laws run
                    // lane by lane (contact::batch); the forces are then summed in
                    // pair order, so the sums are those of a pair-by-pair loop.
                    let mut out = ChunkOut {
                        params,
                        sc: &mut *sc,
                        pool: &mut *pool,
                        rp: &mut *rp,
                        fc: &mut *fc,
                        tc: &mut *tc,
                        uc: &mut *uc,
                        cc: &mut *cc,
                        rc: &mut *rc,
                        xc: &mut *xc,
                        worst: (0.0f64, usize::MAX),
                        lo,
                        hi,
                        chunk,
                        p0,
                        any_cdt,
                        cdt_relative,
                        dt,
                    };
                    // Row by row: the first particle's data are read once per row.
                    let mut q = 0usize;
                    for i in lo..hi {
                        let qe = first_start[i + 1] as usize - p0;
                        if q == qe {
                            continue;
                        }
                        let xi = pos[i];
                        let si = species[i] as usize;
                        let ri = kinds[si].radius;
                        let row = si * ns;
                        while q < qe {
                            let s = &mut out.sc[q];
                            let j = s.j as usize;
                            let d = xi - pos[j];
                            let sj = species[j] as usize;
                            let rj = kinds[sj].radius;
                            let dist2 = d.norm_sq();
                            let sum = ri + rj;
                            if dist2 >= sum * sum {
                                if s.h != neighbor::FREE {
                                    out.pool.release(s.h);
                                    s.h = neighbor::FREE;
                                    if with_roll {
                                        out.rp[q] = D::A::zero();
                                    }
                                }
                            } else {
                                let cp = (row + sj) as u32;
                                let fresh = s.h == neighbor::FREE;
                                batch.push_keyed(
                                    cp,
                                    &params[cp as usize],
                                    &PairIn {
                                        d,
                                        dist2,
                                        ri,
                                        rj,
                                        dv: vel[i] - vel[j],
                                        dvp: vpred[i] - vpred[j],
                                        wi: omega[i],
                                        wj: omega[j],
                                        wpi: wpred[i],
                                        wpj: wpred[j],
                                        disp: if fresh {
                                            D::V::zero()
                                        } else {
                                            out.pool.disp[s.h as usize]
                                        },
                                        fresh,
                                        share: if cdt_relative {
                                            f64::from(roll_share[i].min(roll_share[j]))
                                        } else {
                                            1.0
                                        },
                                    },
                                );
                                pending.push(Pending {
                                    q: q as u32,
                                    i: i as u32,
                                    j: j as u32,
                                    cp,
                                    fresh,
                                });
                                if batch.is_full() {
                                    out.flush(batch, pending, pair_model, need_mid);
                                }
                            }
                            q += 1;
                        }
                    }
                    if batch.len > 0 {
                        out.flush(batch, pending, pair_model, need_mid);
                    }
                    let worst = out.worst;
                    let mut worst_w = (0.0f64, usize::MAX);
                    let mut q = 0usize;
                    for i in lo..hi {
                        let end = wall_start[i + 1] as usize - w0;
                        while q < end {
                            let s = &mut wc[q];
                            let w = s.w as usize;
                            q += 1;
                            let wall = &walls[w];
                            let r = kinds[species[i] as usize].radius;
                            let x3 = v3(D::to3(pos[i], plane_y));
                            let hit = match &still_planes[w] {
                                Some(plane) => plane.contact(x3, r),
                                None => wall_contact::<D>(wall, x3, time, r),
                            };
                            let Some((d, nrm)) = hit else {
                                if s.h != neighbor::FREE {
                                    pool.release(s.h);
                                    s.h = neighbor::FREE;
                                    if with_roll {
                                        rw[q - 1] = D::A::zero();
                                    }
                                }
                                continue;
                            };
                            let delta = r - d;
                            let ov = delta / r;
                            if ov > worst_w.0 {
                                // the wall slot, as `worst` holds the pair slot
                                worst_w = (ov, w0 + q - 1);
                            }
                            let li = d.max(0.0);
                            let vw = D::from3([wall.velocity.x, wall.velocity.y, wall.velocity.z]);
                            let cp = &wall_params[species[i] as usize * nw + w];
                            let kin = ContactKin::<D> {
                                n: nrm,
                                delta,
                                li,
                                lj: 0.0,
                                v_mid: vel[i] - vw - D::cross_av(omega[i] * li, nrm),
                                v_pred: vpred[i] - vw - D::cross_av(wpred[i] * li, nrm),
                                w_rel_mid: omega[i],
                                roll_share: if cdt_relative {
                                    f64::from(roll_share[i])
                                } else {
                                    1.0
                                },
                            };
                            let roll = if with_roll {
                                &mut rw[q - 1]
                            } else {
                                &mut no_roll
                            };
                            let mut state = pool.state(s.h);
                            let out = contact::evaluate(cp, &kin, &mut state, roll, dt);
                            if s.h == neighbor::FREE {
                                s.h = pool.alloc(state.disp);
                            } else {
                                pool.disp[s.h as usize] = state.disp;
                            }
                            let a = i - lo;
                            fc[a] += out.f;
                            tc[a] += out.ti;
                            uc[a] = true;
                            if any_cdt {
                                cc[a] += out.cdt_i;
                            }
                            if cdt_relative {
                                rc[a] += 1;
                            }
                        }
                    }
                    (worst, worst_w)
                },
            );
            let pick = |a: (f64, usize), b: (f64, usize)| {
                if a.0 > b.0 || (a.0 == b.0 && a.1 < b.1) {
                    a
                } else {
                    b
                }
            };
            results.into_iter().fold(
                ((0.0, usize::MAX), (0.0, usize::MAX)),
                |(wa, wb), (pa, pb)| (pick(wa, pa), pick(wb, pb)),
            )
        };
        let tm = Instant::now();
        self.timers.pairs += tm - t0;
        let bad;
        // Contributions of pairs from other chunks, one task per receiving chunk, source
        // chunk by source chunk in pair order (so each particle receives them in global
        // pair order, whatever the thread count), then the CDT torque.
        {
            let Particles {
                force,
                torque,
                touched,
                cdt,
                pos,
                vel,
                omega,
                vpred,
                wpred,
                pos_at_build,
                species,
                kinds,
                ..
            } = &mut self.p;
            let (species, kinds, pos_at_build) = (&*species, &*kinds, &*pos_at_build);
            let scale_of = |i: usize| build_scale(&self.pairs.levels, &self.level_scale, i);
            let h = 0.5 * dt;
            let chunk = self.pairs.chunk.max(1);
            let nchunks = n.div_ceil(chunk);
            let cross = &self.pairs.cross;
            let ends: Vec<usize> = (1..=nchunks).map(|c| (c * chunk).min(n)).collect();
            let cdt_parts = parts_or_empty(any_cdt, cdt, ends.clone(), nchunks);
            let count_parts =
                parts_or_empty(cdt_relative, &mut self.roll_count, ends.clone(), nchunks);
            let share_parts = parts_or_empty(cdt_relative, &mut self.roll_share, ends, nchunks);
            let items: Vec<_> = force
                .chunks_mut(chunk)
                .zip(torque.chunks_mut(chunk))
                .zip(touched.chunks_mut(chunk))
                .zip(
                    cdt_parts
                        .into_iter()
                        .zip(count_parts.into_iter().zip(share_parts)),
                )
                .zip(vel.chunks_mut(chunk).zip(omega.chunks_mut(chunk)))
                .zip(
                    pos.chunks_mut(chunk)
                        .zip(vpred.chunks_mut(chunk).zip(wpred.chunks_mut(chunk))),
                )
                .collect();
            bad = team::run(
                items,
                &bounds,
                || (),
                |_, d, (((((fc, tc), uc), (cc, (rc, sh))), (vc, wc)), (xc, (vpc, wpc)))| {
                    let lo = d * chunk;
                    for src in 0..nchunks {
                        for c in &cross[src * nchunks + d] {
                            let a = c.j as usize - lo;
                            fc[a] -= c.f;
                            tc[a] += c.tj;
                            uc[a] = true;
                            if any_cdt {
                                cc[a] += c.cdt_j;
                            }
                            if cdt_relative {
                                rc[a] += 1;
                            }
                        }
                    }
                    // the next pass's cap shares, from this pass's contacts
                    for (s, &c) in sh.iter_mut().zip(rc.iter()) {
                        *s = share_of(c);
                    }
                    if any_cdt {
                        for (a, t) in tc.iter_mut().enumerate() {
                            let cd = cc[a];
                            if cd > 0.0 {
                                let i = lo + a;
                                *t += if cdt_explicit {
                                    cdt_explicit_torque::<D>(cd, wc[a])
                                } else {
                                    cdt_torque::<D>(
                                        cd,
                                        wc[a],
                                        *t,
                                        kinds[species[i] as usize].inertia,
                                        dt,
                                    )
                                };
                            }
                        }
                    }
                    let mut bad = usize::MAX;
                    let mut d2 = 0.0f64;
                    if kick {
                        for (a, (v, w)) in vc.iter_mut().zip(wc.iter_mut()).enumerate() {
                            let i = lo + a;
                            let k = &kinds[species[i] as usize];
                            *v += fc[a] * (k.inv_mass * h);
                            *w += tc[a] * (k.inv_inertia * h);
                            if drift {
                                let x = &mut xc[a];
                                let r2 = kick_drift::<D>(
                                    x,
                                    v,
                                    &mut vpc[a],
                                    w,
                                    &mut wpc[a],
                                    (fc[a], tc[a]),
                                    k,
                                    (pos_at_build[i], scale_of(i)),
                                    dt,
                                );
                                d2 = d2.max(r2);
                            }
                            if bad == usize::MAX
                                && !(v.is_finite() && w.is_finite() && xc[a].is_finite())
                            {
                                bad = i;
                            }
                        }
                    }
                    (bad, d2)
                },
            )
            .into_iter()
            .fold((usize::MAX, 0.0f64), |(ba, da), (bb, db)| {
                (ba.min(bb), da.max(db))
            });
        }
        self.timers.gather += tm.elapsed();
        self.roll_valid = self.cdt_relative;
        if worst.0 > MAX_OVERLAP {
            let k = worst.1;
            let i = self.pairs.first_start.partition_point(|&s| s as usize <= k) - 1;
            let j = self.pairs.slots[k].j as usize;
            let p = &self.p;
            let d = p.pos[i] - p.pos[j];
            let n = d * (1.0 / d.norm_sq().sqrt());
            let approach = -(p.vel[i] - p.vel[j]).dot(&n);
            let r = p.radius(i).min(p.radius(j));
            let materials = [self.material_of(i), self.material_of(j)];
            return Err(Error::Run(format!(
                "unstable at t = {:.6e} s (step {}): particles {} (species \"{}\") and {} (species \"{}\") overlap by {:.1} % of the smaller radius (limit {:.0} %); {}",
                self.time,
                self.steps + 1,
                self.p.id[i],
                self.species_name(i),
                self.p.id[j],
                self.species_name(j),
                100.0 * worst.0,
                100.0 * MAX_OVERLAP,
                self.overlap_cause(worst.0, ("they approach", approach), r, &materials)
            )));
        }
        if worst_wall.0 > MAX_OVERLAP {
            let k = worst_wall.1;
            let i = self.pairs.wall_start.partition_point(|&s| s as usize <= k) - 1;
            let w = self.pairs.walls[k].w as usize;
            let r = self.p.radius(i);
            let x = v3(D::to3(self.p.pos[i], self.plane_y));
            // its normal towards the particle now (none once the particle is far past it)
            let n =
                wall_contact::<D>(&self.walls[w], x, self.time, r).map_or(D::V::zero(), |(_, n)| n);
            let u = self.walls[w].velocity;
            let vw = D::from3([u.x, u.y, u.z]);
            let approach = -(self.p.vel[i] - vw).dot(&n);
            let materials = [
                self.material_of(i),
                self.scene.materials[self.walls[w].material].name.as_str(),
            ];
            return Err(Error::Run(format!(
                "unstable at t = {:.6e} s (step {}): particle {} (species \"{}\") overlaps {} by {:.1} % of its radius (limit {:.0} %); {}",
                self.time,
                self.steps + 1,
                self.p.id[i],
                self.species_name(i),
                match self.scene.walls[w].name() {
                    Some(name) => format!("wall \"{name}\""),
                    None => format!("wall {}", w + 1),
                },
                100.0 * worst_wall.0,
                100.0 * MAX_OVERLAP,
                self.overlap_cause(worst_wall.0, ("it approaches", approach), r, &materials)
            )));
        }
        Ok(bad)
    }

    /// Metrics specific to the native engine (for `metrics.json` `extra`).
    pub fn extra_metrics(&self) -> serde_json::Map<String, serde_json::Value> {
        let mut m = serde_json::Map::new();
        let (sched, ins, post, drop, retries, idrop) = self.feed_stats();
        m.insert("dimension".into(), (D::DIM as u64).into());
        m.insert("critical_time_step_s".into(), self.crit.critical().into());
        m.insert("hertz_time_step_s".into(), self.crit.hertz.into());
        m.insert("hertz_pair".into(), self.crit.hertz_pair.clone().into());
        m.insert("speed_estimate_m_s".into(), self.crit.v_max.into());
        m.insert("rebuilds".into(), self.rebuilds.into());
        m.insert(
            "pairs_in_list".into(),
            (self.pairs.slots.len() as u64).into(),
        );
        m.insert(
            "pairs_touching".into(),
            (self.touching_count() as u64).into(),
        );
        m.insert(
            "pairs_across_chunks".into(),
            (self.pairs.cross_pair_count() as u64).into(),
        );
        m.insert(
            "wall_entries".into(),
            (self.pairs.walls.len() as u64).into(),
        );
        m.insert(
            "removed_outside_domain".into(),
            (self.removed as u64).into(),
        );
        m.insert("feed_scheduled".into(), (sched as u64).into());
        m.insert("feed_inserted".into(), (ins as u64).into());
        m.insert("feed_postponed_in_schedule".into(), (post as u64).into());
        m.insert("feed_dropped_in_schedule".into(), (drop as u64).into());
        m.insert("feed_insert_retries".into(), retries.into());
        m.insert("feed_dropped_at_insertion".into(), (idrop as u64).into());
        m.insert("tank_offset_m".into(), self.tank_offset.into());
        m.insert(
            "bytes_per_particle".into(),
            self.bytes_per_particle().into(),
        );
        m.insert(
            "bytes_per_particle_parts".into(),
            serde_json::Value::Object(
                self.bytes_per_particle_parts()
                    .into_iter()
                    .map(|(k, b)| (k.to_string(), b.into()))
                    .collect(),
            ),
        );
        m.insert("stage_times".into(), self.timers.as_json());
        let (shared, solo, taken) = team::counts();
        m.insert(
            "team".into(),
            serde_json::json!({
                "calls_shared": shared,
                "calls_alone": solo,
                "chunks_taken": taken,
            }),
        );
        let mut pairs = serde_json::Map::new();
        for (a, sa) in self.scene.species.iter().enumerate() {
            for (b, sb) in self.scene.species.iter().enumerate().skip(a) {
                // the species' first size classes: these entries are per material pair
                let c = self.contact_params(self.kind_base[a], self.kind_base[b]);
                pairs.insert(
                    format!("{}/{}", sa.name, sb.name),
                    serde_json::json!({
                        "restitution_input": c.restitution,
                        "beta": c.beta,
                        "restitution_effective": effective_restitution(c.beta),
                        "rolling_model": c.rolling.as_str(),
                    }),
                );
            }
        }
        m.insert("contact_pairs".into(), pairs.into());
        m
    }
}
