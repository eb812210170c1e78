//! The feed: *generating* particles (which species, when — Eqs. 91–93) apart from
//! *placing* them (where, without overlap), both a pure function of the scene.
//!
//! [`schedule`] returns every insertion of a run — time, species, position, velocity — so
//! the native engine, and the LIGGGHTS/YADE bridges, can all feed exactly the same
//! particles. The feed tank (Fig. 9) is not part of the schedule: the engine shifts each
//! position up by the tank's current offset when it inserts it.
//!
//! # Generation
//! The per-species number rates r_c, r_f come from [`crate::scene::Feed::number_rates`]
//! (the net volume rate and M_i by Eq. 91; with equal densities Eq. 92 solved for
//! N_f/N_c, i.e. Eq. 93 with x_f = M_i). Species s is inserted at the regular times
//! t_k = start + (k + ½)/r_s, k = 0, 1, … while t_k < stop, so any interval of length T
//! holds r_s T particles of species s up to one (the binary composition is exact at every
//! scale, not only on average). The two streams are merged by time (ties: coarse first).
//!
//! A polydisperse species (`size_spread`) feeds its size classes in equal numbers,
//! stratified: each run of K consecutive insertions of the species holds every one of its
//! K classes once, in an order shuffled per block (ChaCha8 seeded from `run.seed` and the
//! species index, a stream of its own, so the placements of a monodisperse scene are
//! untouched). Its number rate follows from the mean particle volume over the classes.
//!
//! # Placement
//! Each particle gets a uniformly random centre (ChaCha8 seeded with `run.seed`) inside
//! the region, inset by its radius (centred on an axis where the region is thinner than
//! the particle; in planar scenes y = `plane_y`). A candidate must not overlap any
//! particle inserted before it: all fed particles start with the same velocity and fall
//! with the same gravity, so while in free flight they move rigidly together and the
//! earlier particle's position at time t is p + v(t − t₀) + ½ g (t − t₀)² exactly. Earlier
//! particles that have left the region (grown by one largest diameter) are no longer
//! checked. After [`MAX_TRIES`] (2000) rejected candidates the insertion is postponed by a quarter of its
//! diameter's travel time at the feed speed (at least 0.05 m/s) and tried again — also
//! past `stop`, so that the feed delivers exactly its composition; only one postponed
//! beyond the end of the run is dropped. [`plan`] reports how many were postponed and
//! dropped.

use crate::error::{Error, Result};
use crate::scene::Scene;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// Random candidates tried before an insertion is postponed.
pub const MAX_TRIES: usize = 2000;

/// One particle to insert.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Insertion {
    /// s.
    pub time: f64,
    /// Index into the scene's species.
    pub species: usize,
    /// Size class within the species (0 for a monodisperse one; see
    /// [`crate::scene::Species::class_diameters`]).
    #[serde(skip_serializing_if = "is_zero")]
    pub class: usize,
    /// m (before the tank offset).
    pub position: [f64; 3],
    /// m/s.
    pub velocity: [f64; 3],
}

/// A schedule with its statistics.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FeedPlan {
    pub insertions: Vec<Insertion>,
    /// Insertions postponed at least once for lack of space.
    pub postponed: usize,
    /// Insertions dropped because they could not be placed before the feed stopped.
    pub dropped: usize,
}

/// All insertions of a run, in time order (empty without a feed).
pub fn schedule(scene: &Scene) -> Result<Vec<Insertion>> {
    Ok(plan(scene)?.insertions)
}

fn is_zero(x: &usize) -> bool {
    *x == 0
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Pending {
    time: f64,
    seq: u64,
    species: usize,
    class: usize,
    postponed: bool,
}
impl Eq for Pending {}
impl Ord for Pending {
    fn cmp(&self, o: &Self) -> Ordering {
        // Min-heap on (time, seq).
        o.time.total_cmp(&self.time).then(o.seq.cmp(&self.seq))
    }
}
impl PartialOrd for Pending {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}

/// The schedule and how many insertions had to be postponed or dropped.
pub fn plan(scene: &Scene) -> Result<FeedPlan> {
    let Some(feed) = &scene.feed else {
        return Ok(FeedPlan {
            insertions: Vec::new(),
            postponed: 0,
            dropped: 0,
        });
    };
    let rates = feed.number_rates(scene).ok_or_else(|| {
        Error::Input("feed: cannot compute number rates (check species and mixing_ratio)".into())
    })?;
    let coarse = scene.species_index(&feed.coarse).ok_or_else(|| {
        Error::Input(format!(
            "feed.coarse = \"{}\": no such species",
            feed.coarse
        ))
    })?;
    let fine = match &feed.fine {
        Some(f) => Some(
            scene
                .species_index(f)
                .ok_or_else(|| Error::Input(format!("feed.fine = \"{f}\": no such species")))?,
        ),
        None => None,
    };
    let start = feed.start;
    let stop = feed.stop_time(&scene.run);
    let end = scene.run.duration;
    let planar = scene.dimension == 2;
    let plane_y = scene.plane_y();
    let mut vel = feed.velocity;
    if planar {
        vel[1] = 0.0;
    }
    let g = scene.gravity;

    let mut heap = BinaryHeap::new();
    let mut seq = 0u64;
    let mut streams = vec![(coarse, rates.coarse)];
    if let Some(f) = fine {
        streams.push((f, rates.fine));
    }
    // Per species: the diameters of its size classes (one for a monodisperse species).
    let class_d: Vec<Vec<f64>> = scene.species.iter().map(|s| s.class_diameters()).collect();
    for &(sp, r) in &streams {
        if r > 0.0 && r.is_finite() {
            let nk = class_d[sp].len();
            let mut order: Vec<usize> = (0..nk).collect();
            let mut class_rng = ChaCha8Rng::seed_from_u64(
                scene.run.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (sp as u64 + 1),
            );
            let mut k = 0u64;
            loop {
                let t = start + (k as f64 + 0.5) / r;
                if t >= stop {
                    break;
                }
                let class = if nk > 1 {
                    let m = (k % nk as u64) as usize;
                    if m == 0 {
                        order.shuffle(&mut class_rng);
                    }
                    order[m]
                } else {
                    0
                };
                heap.push(Pending {
                    time: t,
                    seq: (k << 1) | u64::from(sp != coarse),
                    species: sp,
                    class,
                    postponed: false,
                });
                k += 1;
                seq = seq.max(k);
            }
        }
    }
    let mut next_seq = (seq + 1) << 1;

    let reg = feed.region;
    let d_max = scene.diameter_range().1;
    let speed = (vel[0] * vel[0] + vel[1] * vel[1] + vel[2] * vel[2])
        .sqrt()
        .max(0.05);
    let mut rng = ChaCha8Rng::seed_from_u64(scene.run.seed);
    // (time, position, radius) of recent insertions.
    let mut recent: Vec<(f64, [f64; 3], f64)> = Vec::new();
    let mut out = Vec::new();
    let (mut postponed, mut dropped) = (0usize, 0usize);
    let at = |t0: f64, p: [f64; 3], t: f64| -> [f64; 3] {
        let s = t - t0;
        [
            p[0] + vel[0] * s + 0.5 * g[0] * s * s,
            p[1] + vel[1] * s + 0.5 * g[1] * s * s,
            p[2] + vel[2] * s + 0.5 * g[2] * s * s,
        ]
    };
    while let Some(item) = heap.pop() {
        let t = item.time;
        let sp = &scene.species[item.species];
        let r = 0.5 * class_d[item.species][item.class];
        recent.retain(|&(t0, p, _)| {
            let q = at(t0, p, t);
            (0..3).all(|k| q[k] >= reg.min[k] - d_max && q[k] <= reg.max[k] + d_max)
        });
        let moved: Vec<([f64; 3], f64)> = recent
            .iter()
            .map(|&(t0, p, rr)| (at(t0, p, t), rr))
            .collect();
        let mut placed = None;
        for _ in 0..MAX_TRIES {
            let mut c = [0.0; 3];
            for (k, ck) in c.iter_mut().enumerate() {
                let (lo, hi) = (reg.min[k] + r, reg.max[k] - r);
                *ck = if planar && k == 1 {
                    plane_y
                } else if lo >= hi {
                    0.5 * (reg.min[k] + reg.max[k])
                } else {
                    rng.random_range(lo..hi)
                };
            }
            let free = moved.iter().all(|(q, rr)| {
                let d2 = (0..3).map(|k| (c[k] - q[k]).powi(2)).sum::<f64>();
                d2 >= (r + rr) * (r + rr)
            });
            if free {
                placed = Some(c);
                break;
            }
        }
        match placed {
            Some(c) => {
                if item.postponed {
                    postponed += 1;
                }
                recent.push((t, c, r));
                out.push(Insertion {
                    time: t,
                    species: item.species,
                    class: item.class,
                    position: c,
                    velocity: vel,
                });
            }
            None => {
                let t2 = t + 0.25 * sp.diameter / speed;
                if t2 >= end {
                    dropped += 1;
                    if item.postponed {
                        postponed += 1;
                    }
                } else {
                    heap.push(Pending {
                        time: t2,
                        seq: next_seq,
                        species: item.species,
                        class: item.class,
                        postponed: true,
                    });
                    next_seq += 1;
                }
            }
        }
    }
    Ok(FeedPlan {
        insertions: out,
        postponed,
        dropped,
    })
}
