//! Neighbour search and the contact lists: a Verlet list with skin built from a cell
//! list, particles sorted by cell for locality, and the per-particle wall list. Cost per
//! build O(N); the list holds each pair once.
//!
//! - Cells of size 2 R_max + skin over the particles' bounding box (enlarged when the
//!   box would need more than 4N + 64 cells, so a few far-flung particles cannot blow up
//!   memory); particles are counting-sorted by cell (stable: ties keep their order).
//! - Each particle has an *allowance* h_i ([`Allowance`]): skin/2, or (1 + level) skin/2
//!   for a particle that was fast at the build (the level covers 48 steps of flight at its
//!   speed, up to `run.skin_max` − 1). A pair enters the list when its gap is below
//!   h_i + h_j, and the list stays valid while every particle is within its own allowance
//!   of its build position (and no moving wall has moved more than the smallest margin
//!   left); the engine rebuilds then. A pair left out had a gap of at least h_i + h_j,
//!   which moves of at most h_i and h_j cannot close, so the list misses nothing whatever
//!   the levels; `tests/dem_allowance.rs` checks it against brute force every few steps.
//!   With every allowance skin/2 (`run.skin_max = 1`) this is the classic Verlet list,
//!   to the bit. A pair with a fast particle (level > 0) is kept in the fast one's row,
//!   found by its search on both sides, so that the slow ones, most of a pile, search no
//!   farther than in the classic list, and the cells keep the classic size (sorting a
//!   pile by coarser cells made its pair pass slower: below).
//!   - Why: on a pour the falling feed stream sets how often a classic list is rebuilt.
//!     On `segregation-slot-case2-ci` (skin 0.1 d_f = 67 µm, the stream at 0.7 m/s
//!     moving 4 µm a step) the list was rebuilt every 8.6 steps, and in 98 % of the
//!     builds the particle that had moved skin/2 was one in free flight; the particles
//!     in contact had moved 0.6 skin/2 on average by then. With levels up to 6 the
//!     builds of a full run fall to a quarter (case 2: 15 023 → 3 529) and the time per
//!     particle-step by 6–30 % on the pours measured (ABBA against the classic list,
//!     docs/measured/bench-pour/allowance.md).
//! - A particle inserted between builds is appended with its own pairs
//!   ([`PairList::append_particle`]): found from the build's cells (±[`Search::span`]
//!   cells, 2 for the classic list, which covers particles displaced by up to h_max since
//!   the build) and among the particles appended since — no rebuild per insertion.
//! - Pairs are stored by first particle (CSR, `first_start`), so the pairs of a fixed
//!   block ("chunk") of particles are contiguous. The force pass runs one chunk per task:
//!   a pair whose both particles lie in the chunk adds its force to both directly; a
//!   *touching* pair whose second particle lies in another chunk appends what that
//!   particle receives to its chunk's [`CrossOut`] buffer for the chunk of that particle
//!   ([`PairList::cross`]: one buffer per (source, destination) chunk). Afterwards each
//!   destination chunk, one task each, adds its buffers from every source chunk in
//!   chunk order, each in pair order. So every particle gets
//!   its cross-chunk contributions in global pair order, as from a per-particle index of
//!   all cross pairs (the design before, which kept 64 bytes per cross pair, touching or
//!   not, plus the index: ~55 of the pour's bytes per particle against ~20 now). The
//!   chunk size depends only on the particle count, never on the thread count, so every
//!   sum is taken in the same order and results are bit-identical for any number of
//!   threads.
//! - Contact history is carried over a rebuild by the particles' old indices (the old
//!   list is searched by first particle; no hashing).

use super::contact::history::ContactState;
use super::particles::{Radii, push_lean};
use super::team;
use crate::math::{Dim, Vector};

/// One neighbour pair: its second particle `j` (the first, i, is the row:
/// `first_start`) and where its contact state is, `h` (an entry of its chunk's
/// [`Pool`], or [`FREE`] while the two are not touching). Most pairs of a Verlet list are
/// not touching (on the pour ~2 of ~4 per particle), so the state lives only where there
/// is one: 8 bytes per pair plus 24 per touching pair in 3D, against 32 per pair.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PairSlot {
    pub j: u32,
    pub h: u32,
}

/// [`PairSlot::h`] of a pair that is not touching.
pub const FREE: u32 = u32::MAX;

/// The tangential spring displacements of one chunk's touching pairs; entries of pairs
/// that separated are reused (last freed, first reused: the same order whatever the
/// thread count, since a chunk is one task). Rebuilt compact at every list build.
#[derive(Debug, Clone)]
pub struct Pool<D: Dim> {
    pub disp: Vec<D::V>,
    pub free: Vec<u32>,
}

impl<D: Dim> Default for Pool<D> {
    fn default() -> Self {
        Self {
            disp: Vec::new(),
            free: Vec::new(),
        }
    }
}

impl<D: Dim> Pool<D> {
    /// Store `d`; its entry.
    #[inline]
    pub fn alloc(&mut self, d: D::V) -> u32 {
        match self.free.pop() {
            Some(h) => {
                self.disp[h as usize] = d;
                h
            }
            None => {
                push_lean(&mut self.disp, d);
                (self.disp.len() - 1) as u32
            }
        }
    }
    #[inline]
    pub fn release(&mut self, h: u32) {
        self.free.push(h);
    }
    /// The contact state behind slot entry `h` ([`FREE`]: not touching).
    #[inline]
    pub fn state(&self, h: u32) -> ContactState<D> {
        match h {
            FREE => ContactState::default(),
            h => ContactState {
                touching: true,
                disp: self.disp[h as usize],
            },
        }
    }
}

/// [`Kept::src`] of an entry without a contact state to carry over.
pub const NONE: u32 = u32::MAX;

/// How far each particle may move before the list must be rebuilt (its *allowance*,
/// half a skin): `half` (the scene's skin/2) times 1 + its level. A pair enters the list
/// when its gap is below the sum of its particles' allowances (so below the skin when
/// every level is 0, the classic Verlet list), and the list stays valid while every
/// particle is within its own allowance of its build position: a pair that was not listed
/// had a gap of at least h_i + h_j, which moves of at most h_i and h_j cannot close.
/// `levels` is empty when every level is 0.
#[derive(Debug, Clone, Copy)]
pub struct Allowance<'a> {
    pub half: f64,
    pub levels: &'a [u8],
    /// The largest level any particle may have (sets how far a fast particle and an
    /// insertion search).
    pub max_level: u8,
}

impl Allowance<'_> {
    /// The classic list: every particle's allowance is skin/2.
    pub fn uniform(skin: f64) -> Allowance<'static> {
        Allowance {
            half: 0.5 * skin,
            levels: &[],
            max_level: 0,
        }
    }
    /// The allowance of level `l` (`half` at level 0).
    #[inline]
    pub fn of_level(&self, l: u8) -> f64 {
        if l > 0 {
            self.half * f64::from(1 + u32::from(l))
        } else {
            self.half
        }
    }
    /// Particle i's allowance.
    #[inline]
    pub fn of(&self, i: usize) -> f64 {
        self.of_level(self.levels.get(i).copied().unwrap_or(0))
    }
    /// The largest allowance of any particle.
    pub fn max(&self) -> f64 {
        self.of_level(self.max_level)
    }
}

/// An entry of a list build: its index `x` (the partner j, or the wall) and where the
/// old list keeps its contact state (`src`, meaningful only to the build that made it;
/// [`NONE`]: no state, not touching). 8 bytes, so that a build moves 8 bytes an entry
/// through its rows instead of the state's 40.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Kept {
    pub x: u32,
    pub src: u32,
}

/// (index, state) entries as [`Kept`] ones whose `src` is the entry's own position.
fn kept_of<D: Dim>(full: &[(u32, ContactState<D>)]) -> Vec<Kept> {
    full.iter()
        .enumerate()
        .map(|(k, e)| Kept {
            x: e.0,
            src: if e.1.touching { k as u32 } else { NONE },
        })
        .collect()
}

/// The slots of entries in rows `starts` (particle i's entries are
/// `full[starts[i]..starts[i + 1]]`), made by `slot(x, h)`: each entry with a state
/// (`src` not [`NONE`]; its spring `disp(i, entry)`) gets an entry `h` of its particle's
/// chunk's pool, in list order, the others [`FREE`]. The pools are first given room for
/// exactly those entries, so that a list build leaves no doubling slack; they grow by
/// 1/16 from there ([`push_lean`]).
fn pooled<D: Dim, S: Send>(
    pools: &mut [Pool<D>],
    chunk: usize,
    starts: &[u32],
    full: &[Kept],
    disp: impl Fn(usize, &Kept) -> D::V + Sync,
    slot: impl Fn(u32, u32) -> S + Sync,
) -> Vec<S> {
    let n = starts.len().saturating_sub(1);
    let row = |i: usize| &full[starts[i] as usize..starts[i + 1] as usize];
    // One task per chunk (each owns its pool), concatenated in chunk order.
    let bounds = team::split(&vec![1; pools.len()], rayon::current_num_threads());
    let parts: Vec<Vec<S>> = team::run(
        pools.iter_mut().collect(),
        &bounds,
        || (),
        |_, c, pool: &mut Pool<D>| {
            let rows = c * chunk..((c + 1) * chunk).min(n);
            let k: usize = rows
                .clone()
                .map(|i| row(i).iter().filter(|e| e.src != NONE).count())
                .sum();
            pool.disp.reserve_exact(k);
            let mut out = Vec::with_capacity(rows.clone().map(|i| row(i).len()).sum());
            for i in rows {
                for e in row(i) {
                    let h = if e.src == NONE {
                        FREE
                    } else {
                        pool.alloc(disp(i, e))
                    };
                    out.push(slot(e.x, h));
                }
            }
            out
        },
    );
    let mut out = Vec::with_capacity(full.len());
    for p in parts {
        out.extend(p);
    }
    out
}

/// What a touching pair whose particles lie in different chunks hands to its second
/// particle `j`.
#[derive(Debug, Clone, Copy)]
pub struct CrossOut<D: Dim> {
    /// Force on the first particle (`j` receives −f).
    pub f: D::V,
    /// Torque on `j`.
    pub tj: D::A,
    /// `cdt` magnitude μr |F_n| L_j for `j`.
    pub cdt_j: f64,
    pub j: u32,
}

/// A (particle, wall) entry: a wall `w` the particle may reach before the next rebuild,
/// and where its contact state is, `h` (an entry of the particle's chunk's [`Pool`], as
/// for pairs, or [`FREE`] while the two are not touching): 8 bytes per entry plus 24 per
/// touching wall contact in 3D, against 40 per entry with the state inline.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WallSlot {
    pub w: u32,
    pub h: u32,
}

/// The chunk size for `n` particles: a function of `n` only (see the module docs).
pub fn chunk_size(n: usize) -> usize {
    (n / 16).clamp(256, 4096)
}

/// The Verlet list, its cross-chunk bookkeeping and the wall list.
#[derive(Debug, Clone)]
pub struct PairList<D: Dim> {
    /// Sorted by first particle `i`.
    pub slots: Vec<PairSlot>,
    /// Contact states of the touching pairs, one pool per chunk.
    pub pools: Vec<Pool<D>>,
    /// Pairs with first particle i: `slots[first_start[i]..first_start[i + 1]]`.
    pub first_start: Vec<u32>,
    /// Particles per chunk.
    pub chunk: usize,
    /// Scratch of the force pass, one buffer per (source chunk `a`, destination chunk
    /// `b`) at `a * chunks + b`: the outputs of a's touching pairs whose second particle
    /// lies in b, in pair order.
    pub cross: Vec<Vec<CrossOut<D>>>,
    /// Wall entries sorted by particle: `walls[wall_start[i]..wall_start[i + 1]]`.
    pub walls: Vec<WallSlot>,
    pub wall_start: Vec<u32>,
    /// Whether the scene has an `epsd` pair: then `roll` and `wall_roll` hold one rolling
    /// spring torque per slot of `slots` and of `walls` (else both stay empty).
    pub with_roll: bool,
    pub roll: Vec<D::A>,
    pub wall_roll: Vec<D::A>,
    /// The cell search of the last build (for particles appended since).
    pub search: Option<Search>,
    /// Per particle its allowance level at this build ([`Allowance`]; empty when the
    /// scene gives every particle the same skin).
    pub levels: Vec<u8>,
}

/// The cells of the last build: particles `cell_start[c]..cell_start[c+1]` (indices at the
/// build, sorted by cell) lie in cell c; particles from `built` on were appended since.
#[derive(Debug, Clone)]
pub struct Search {
    pub grid: Grid,
    pub cell_start: Vec<u32>,
    pub built: usize,
    /// Cells on each side of a point that [`near_particles`] visits ([`Search::span`]).
    pub span: usize,
}

impl Search {
    /// Cells on each side that hold every particle whose build position may lie within
    /// 2 R_max + 4 h_max of a point (a partner of an inserted particle: within
    /// r_i + r_j + h_i + 2 h_j of it now, and up to h_j from its build position): 2 for
    /// the classic list, more when the largest allowance h_max is large against the
    /// cells.
    pub fn span(size: f64, r_max: f64, h_max: f64) -> usize {
        (((2.0 * r_max + 4.0 * h_max) / size).ceil() as usize).max(2)
    }
}

impl<D: Dim> Default for PairList<D> {
    fn default() -> Self {
        Self {
            slots: Vec::new(),
            pools: Vec::new(),
            first_start: Vec::new(),
            chunk: 0,
            cross: Vec::new(),
            walls: Vec::new(),
            wall_start: Vec::new(),
            with_roll: false,
            roll: Vec::new(),
            wall_roll: Vec::new(),
            search: None,
            levels: Vec::new(),
        }
    }
}

impl<D: Dim> PairList<D> {
    pub fn bytes(&self) -> usize {
        self.bytes_parts().iter().map(|&(_, b)| b).sum()
    }

    /// [`PairList::bytes`] by part, in bytes (capacity, not length): the pair slots, the
    /// contact states (tangential springs) of touching pairs and wall contacts, the
    /// cross-chunk buffers, the wall slots, the rolling springs (`epsd` only), the row
    /// starts, and the cell index kept for insertions between builds.
    pub fn bytes_parts(&self) -> [(&'static str, usize); 8] {
        use std::mem::size_of;
        [
            ("pair_slots", self.slots.capacity() * size_of::<PairSlot>()),
            (
                "contact_states",
                self.pools.capacity() * size_of::<Pool<D>>()
                    + self
                        .pools
                        .iter()
                        .map(|p| p.disp.capacity() * size_of::<D::V>() + p.free.capacity() * 4)
                        .sum::<usize>(),
            ),
            (
                "cross_buffers",
                self.cross.capacity() * size_of::<Vec<CrossOut<D>>>()
                    + self
                        .cross
                        .iter()
                        .map(|c| c.capacity() * size_of::<CrossOut<D>>())
                        .sum::<usize>(),
            ),
            ("wall_slots", self.walls.capacity() * size_of::<WallSlot>()),
            (
                "rolling_springs",
                (self.roll.capacity() + self.wall_roll.capacity()) * size_of::<D::A>(),
            ),
            (
                "row_starts",
                (self.first_start.capacity() + self.wall_start.capacity()) * 4,
            ),
            (
                "cell_index",
                self.search
                    .as_ref()
                    .map(|s| s.cell_start.capacity() * 4)
                    .unwrap_or(0),
            ),
            ("allowance_levels", self.levels.capacity()),
        ]
    }

    /// Particles the list covers.
    pub fn len(&self) -> usize {
        self.first_start.len().saturating_sub(1)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The chunks of each of `threads` threads in the force pass ([`team::split`]),
    /// balancing an estimate of each chunk's cost from the instruction profile of the
    /// pour (docs/measured/bench-pour/instruction-profile.md): ~40 instructions a list
    /// entry, ~420 a touching pair or wall contact (gather, law, sum), ~60 a particle
    /// (gravity, kick, drift), a wall entry tested ~20. `n` is the particle count (the
    /// list covers every particle, appended ones included). Before the list covers `n`
    /// particles (no build yet) it gives one group, which [`team::run`] runs on the
    /// calling thread.
    pub fn thread_bounds(&self, n: usize, threads: usize) -> Vec<usize> {
        let chunk = self.chunk.max(1);
        let nchunks = n.div_ceil(chunk);
        if threads <= 1 || self.first_start.len() < n + 1 || self.wall_start.len() < n + 1 {
            return vec![0, nchunks];
        }
        let costs: Vec<u64> = (0..nchunks)
            .map(|c| {
                let (lo, hi) = (c * chunk, ((c + 1) * chunk).min(n));
                let entries = u64::from(self.first_start[hi] - self.first_start[lo]);
                let walls = u64::from(self.wall_start[hi] - self.wall_start[lo]);
                let live = self
                    .pools
                    .get(c)
                    .map_or(0, |p| p.disp.len().saturating_sub(p.free.len()) as u64);
                40 * entries + 420 * live + 20 * walls + 60 * (hi - lo) as u64
            })
            .collect();
        team::split(&costs, threads)
    }

    /// Number of chunks.
    pub fn chunks(&self) -> usize {
        self.len().div_ceil(self.chunk.max(1))
    }

    /// Pair range of particles `lo..hi`.
    pub fn pair_range(&self, lo: usize, hi: usize) -> std::ops::Range<usize> {
        self.first_start[lo] as usize..self.first_start[hi] as usize
    }

    /// One cross-output buffer per pair of chunks and one state pool per chunk (after a
    /// build or an append; buffers keep their capacity).
    pub fn index_cross(&mut self) {
        let chunks = self.chunks();
        self.cross.resize_with(chunks * chunks, Vec::new);
        self.pools.resize_with(chunks, Pool::default);
    }

    /// The contact state of slot `k`, whose first particle (row) is `i`.
    pub fn state_at(&self, i: usize, k: usize) -> ContactState<D> {
        self.pools[i / self.chunk.max(1)].state(self.slots[k].h)
    }

    /// The contact state of wall entry `k`, whose particle is `i`.
    pub fn wall_state_at(&self, i: usize, k: usize) -> ContactState<D> {
        self.pools[i / self.chunk.max(1)].state(self.walls[k].h)
    }

    /// Set the wall list from (wall, state) entries in particle order with row starts
    /// `wall_start` (after [`PairList::set_slots`], which makes the pools): the touching
    /// ones get pool entries, in list order.
    pub fn set_walls(&mut self, full: Vec<(u32, ContactState<D>)>, wall_start: Vec<u32>) {
        let kept = kept_of(&full);
        self.set_walls_kept(kept, wall_start, |_, e| full[e.src as usize].1.disp);
    }

    /// [`PairList::set_walls`] from [`Kept`] entries, `disp(i, entry)` giving the spring of
    /// an entry with a `src`.
    pub fn set_walls_kept(
        &mut self,
        full: Vec<Kept>,
        wall_start: Vec<u32>,
        disp: impl Fn(usize, &Kept) -> D::V + Sync,
    ) {
        let chunk = self.chunk.max(1);
        self.walls = pooled(&mut self.pools, chunk, &wall_start, &full, disp, |w, h| {
            WallSlot { w, h }
        });
        self.wall_start = wall_start;
    }

    /// Set `slots` from (j, state) entries in list order (rows `first_start`, chunks
    /// `chunk` already set): the touching ones get pool entries, in list order.
    pub fn set_slots(&mut self, full: Vec<(u32, ContactState<D>)>) {
        let kept = kept_of(&full);
        self.set_slots_kept(&kept, |_, e| full[e.src as usize].1.disp);
    }

    /// [`PairList::set_slots`] from [`Kept`] entries, `disp(i, entry)` giving the spring
    /// of an entry with a `src`.
    fn set_slots_kept(&mut self, full: &[Kept], disp: impl Fn(usize, &Kept) -> D::V + Sync) {
        let chunk = self.chunk.max(1);
        self.pools = (0..self.chunks()).map(|_| Pool::default()).collect();
        self.slots = pooled(
            &mut self.pools,
            chunk,
            &self.first_start,
            full,
            disp,
            |j, h| PairSlot { j, h },
        );
        self.index_cross();
    }

    /// Pairs of the list whose particles lie in different chunks.
    pub fn cross_pair_count(&self) -> usize {
        let n = self.len();
        let chunk = self.chunk.max(1);
        (0..self.chunks())
            .map(|c| {
                let (lo, hi) = (c * chunk, ((c + 1) * chunk).min(n));
                self.slots[self.pair_range(lo, hi)]
                    .iter()
                    .filter(|s| (s.j as usize) < lo || s.j as usize >= hi)
                    .count()
            })
            .sum()
    }

    /// Append particle `i` = the last of `pos` (inserted since the build), with allowance
    /// level `level` (its build position is where it is now; `half` and `max_level` as in
    /// [`Allowance`]): its pairs with every particle within `radius_i + radius_j + h_i +
    /// 2 h_j` now (1.5 skin when all allowances are skin/2), and its wall entries (`walls_of` lists
    /// the walls within reach). Call [`PairList::index_cross`] after the last append of a
    /// step.
    pub fn append_particle(
        &mut self,
        pos: &[D::V],
        radius: Radii,
        (half, max_level): (f64, u8),
        level: u8,
        walls_of: &[u32],
    ) {
        let i = pos.len() - 1;
        debug_assert_eq!(self.len(), i);
        let x = pos[i];
        let ri = radius.get(i);
        let allow = Allowance {
            half,
            levels: &self.levels,
            max_level,
        };
        let h_i = allow.of_level(level);
        let mut found: Vec<u32> = Vec::new();
        // h_i + 2 h_j, not h_i + h_j: a partner j may already have moved up to h_j from
        // its build position and may move back past it before the next rebuild (up to
        // 2 h_j from where it is now), while the new particle moves up to h_i.
        near_particles::<D>(self.search.as_ref(), pos, x, i, |j| {
            let h_j = allow.of(j);
            let c = ri + radius.get(j) + (h_j + h_j + h_i);
            if (pos[j] - x).norm_sq() < c * c {
                found.push(j as u32);
            }
        });
        for j in found {
            push_lean(&mut self.slots, PairSlot { j, h: FREE });
        }
        push_lean(&mut self.first_start, self.slots.len() as u32);
        if allow.max_level > 0 {
            push_lean(&mut self.levels, level);
        }
        for &w in walls_of {
            push_lean(&mut self.walls, WallSlot { w, h: FREE });
        }
        if self.with_roll {
            self.roll.resize(self.slots.len(), D::A::zero());
            self.wall_roll.resize(self.walls.len(), D::A::zero());
        }
        push_lean(&mut self.wall_start, self.walls.len() as u32);
    }
}

/// Visit every particle (index < `limit`) that may lie within 2 R_max + 3 h_max of `x`
/// now (h_max: the largest [`Allowance`]): those of the build's cells within
/// ±[`Search::span`] cells of x's cell (particles have moved at most h_max since the
/// build) and every particle appended since. Deterministic order.
pub fn near_particles<D: Dim>(
    search: Option<&Search>,
    pos: &[D::V],
    x: D::V,
    limit: usize,
    mut visit: impl FnMut(usize),
) {
    let built = match search {
        Some(s) => {
            let c = s.grid.cell_coords::<D>(&x);
            let mut range = [[0usize; 2]; 3];
            for (k, r) in range.iter_mut().enumerate().take(D::DIM) {
                *r = [
                    c[k].saturating_sub(s.span),
                    (c[k] + s.span).min(s.grid.dims[k] - 1),
                ];
            }
            for cz in range[2][0]..=range[2][1] {
                for cy in range[1][0]..=range[1][1] {
                    for cx in range[0][0]..=range[0][1] {
                        let cell = s.grid.linear([cx, cy, cz]);
                        let (a, b) = (s.cell_start[cell] as usize, s.cell_start[cell + 1] as usize);
                        for j in a..b.min(limit) {
                            visit(j);
                        }
                    }
                }
            }
            s.built
        }
        None => 0,
    };
    for j in built..limit.min(pos.len()) {
        visit(j);
    }
}

/// The cell grid of one build.
///
/// Cells are numbered with the axis of fewest cells fastest and the longest axis slowest
/// (`order`), so that particles sorted by cell have their neighbours close by in memory
/// along every axis: in a slot 25 cm long and 1 cm wide, or a planar bed 20 m long and
/// 3 cm high, neighbours across the short axes are a few cells apart instead of a whole
/// row of the long axis (which, beyond the L2 cache, made a long planar bed cost 1.5×
/// per particle-step what a square one does).
#[derive(Debug, Clone)]
pub struct Grid {
    pub origin: [f64; 3],
    pub size: f64,
    pub dims: [usize; 3],
    /// Axes from fastest to slowest in the cell numbering.
    pub order: [usize; 3],
}

impl Grid {
    /// A grid over `pos` with cells at least `min_size` wide.
    pub fn new<D: Dim>(pos: &[D::V], min_size: f64) -> Self {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in pos {
            for k in 0..D::DIM {
                let x = D::comp(p, k);
                lo[k] = lo[k].min(x);
                hi[k] = hi[k].max(x);
            }
        }
        if pos.is_empty() {
            lo = [0.0; 3];
            hi = [0.0; 3];
        }
        let limit = 4 * pos.len() + 64;
        let mut size = min_size;
        loop {
            let mut dims = [1usize; 3];
            let mut total = 1usize;
            for k in 0..D::DIM {
                dims[k] = (((hi[k] - lo[k]) / size).floor() as usize).saturating_add(1);
                total = total.saturating_mul(dims[k]);
            }
            if total <= limit {
                return Grid::with_dims::<D>(lo, size, dims);
            }
            size *= 1.5;
        }
    }

    /// A grid of `dims` cells of `size` from `origin`; the numbering order follows from
    /// the dims (the used axes by increasing cell count, ties by axis; the unused axis of
    /// the planar model last).
    pub fn with_dims<D: Dim>(origin: [f64; 3], size: f64, dims: [usize; 3]) -> Self {
        let mut order = [0, 1, 2];
        order[..D::DIM].sort_by_key(|&k| (dims[k], k));
        Grid {
            origin,
            size,
            dims,
            order,
        }
    }

    #[inline]
    pub fn cell_coords<D: Dim>(&self, p: &D::V) -> [usize; 3] {
        let mut c = [0usize; 3];
        for (k, ck) in c.iter_mut().enumerate().take(D::DIM) {
            *ck = self.axis_cell(D::comp(p, k), k);
        }
        c
    }

    /// The cell coordinate along axis `k` of the coordinate `x`: non-decreasing in `x`.
    #[inline]
    pub fn axis_cell(&self, x: f64, k: usize) -> usize {
        // ⌊x⌋ for x ≥ 0 by the cast, which truncates; anything below 0 goes to cell 0 by
        // the clamp (the cast takes −1 < x < 0 to 0, NaN to 0 and beyond ±2^63 to the
        // limits), as ⌊x⌋ would. Without the call to `floor` (a library call on baseline
        // x86-64) and through i64, not usize: x86-64 converts to signed integers in one
        // instruction, to unsigned ones in a branch of several (the max and the cast to
        // usize cost about 2 % of a binary pour's instructions).
        let x = (x - self.origin[k]) / self.size;
        (x as i64).clamp(0, self.dims[k] as i64 - 1) as usize
    }

    #[inline]
    pub fn linear(&self, c: [usize; 3]) -> usize {
        let [a, b, s] = self.order;
        let [slow, mid] = self.strides();
        c[s] * slow + c[b] * mid + c[a]
    }

    /// Cells per step along the slowest and the middle axis of the numbering (`order[2]`,
    /// `order[1]`; the fastest is 1): the cell numbering of [`Grid::linear`], so that a
    /// loop over rows can compute a row's first cell without it.
    #[inline]
    pub fn strides(&self) -> [usize; 2] {
        let [a, b, _] = self.order;
        [self.dims[b] * self.dims[a], self.dims[a]]
    }

    pub fn cells(&self) -> usize {
        self.dims[0] * self.dims[1] * self.dims[2]
    }
}

/// The permutation that sorts particles by cell (new index k ← old `perm[k]`), stable.
pub fn sort_by_cell<D: Dim>(grid: &Grid, pos: &[D::V]) -> Vec<u32> {
    let keys: Vec<usize> = team::map(pos, 1024, |p| grid.linear(grid.cell_coords::<D>(p)));
    let mut count = vec![0u32; grid.cells() + 1];
    for &k in &keys {
        count[k + 1] += 1;
    }
    for c in 1..count.len() {
        count[c] += count[c - 1];
    }
    let mut perm = vec![0u32; pos.len()];
    for (i, &k) in keys.iter().enumerate() {
        perm[count[k] as usize] = i as u32;
        count[k] += 1;
    }
    perm
}

/// Build the pair list for particles already sorted by cell on `grid`. `keep(i, j)` says
/// where the old list keeps the state to carry over into a new pair (i, j) ([`NONE`]:
/// none), `disp(i, j, src)` is that state's spring and `keep_roll(i, j, src)` (scenes
/// with `epsd` pairs only) its rolling spring torque. Walls are added by the engine
/// ([`PairList::walls`]; with `keep_roll`, the engine fills `wall_roll` too); the
/// cross-chunk index is built here.
pub fn build_pairs<D: Dim>(
    grid: Grid,
    pos: &[D::V],
    radius: Radii,
    allow: Allowance,
    keep: impl Fn(usize, usize) -> u32 + Sync,
    disp: impl Fn(usize, usize, u32) -> D::V + Sync,
    keep_roll: Option<&dyn Fn(usize, usize, u32) -> D::A>,
) -> PairList<D> {
    let n = pos.len();
    let coords: Vec<[usize; 3]> = team::map(pos, 1024, |p| grid.cell_coords::<D>(p));
    let mut cell_start = vec![0u32; grid.cells() + 1];
    for c in &coords {
        cell_start[grid.linear(*c) + 1] += 1;
    }
    for c in 1..cell_start.len() {
        cell_start[c] += cell_start[c - 1];
    }
    // The radii once, in particle order: the candidate loop below reads them beside the
    // positions instead of through each particle's species (about 170 candidates a
    // particle in a settled Table 1 mixture).
    let rad: Vec<f64> = (0..n).map(|i| radius.get(i)).collect();
    let r_max = rad.iter().copied().fold(0.0, f64::max);
    // Each particle's allowance (all skin/2 without levels: then h_i + h_j is the skin
    // itself, to the bit, and the list is the classic one).
    let hal: Vec<f64> = (0..n).map(|i| allow.of(i)).collect();
    let h_max = allow.max();
    let levels = allow.levels;
    let fast = |j: usize| levels.get(j).is_some_and(|&l| l > 0);
    let (slots, first_start) = build_rows(n, |i, out| {
        let ci = coords[i];
        let (pi, ri, h_i) = (pos[i], rad[i], hal[i]);
        // Which particle's row holds a pair: two slow particles' pair (level 0), the
        // first's, found by its search of the particles after it, as in the classic
        // list; a pair with a fast particle, the fast one's, found by its search of the
        // particles on both sides (two fast ones: the first's). So a slow particle, most
        // of a pile, searches as far as the classic list and no further, and the cells
        // stay the classic 2 R_max + skin, fine enough to sort the pile by.
        let fast_i = fast(i);
        // The cells within i's own reach on each axis: r_i + R_max + h_i + (skin/2, or
        // h_max for a fast i). A partner j lies within r_i + r_j + h_i + h_j, so its cell
        // coordinate lies between those of x_i ± reach (the cell of a coordinate is
        // non-decreasing in it). The cells are 2 R_max + skin wide, so for a slow particle
        // this is at most the ±1 cells around i's; for a fine particle of a 3:1 mixture
        // it is 2 (sometimes 3) cells an axis, not 3, and about half the candidates. The
        // padding (1e-9 of a cell) covers the rounding of x_i ± reach; the list itself is
        // decided by the distance test alone.
        let (reach, span) = if fast_i {
            let reach = ri + r_max + (h_i + h_max) + grid.size * 1e-9;
            (reach, ((reach / grid.size).ceil() as usize).max(1))
        } else {
            (ri + r_max + (h_i + allow.half) + grid.size * 1e-9, 1)
        };
        let mut range = [[0usize; 2]; 3];
        for k in 0..D::DIM {
            let x = D::comp(&pi, k);
            range[k] = [
                grid.axis_cell(x - reach, k).max(ci[k].saturating_sub(span)),
                grid.axis_cell(x + reach, k).min(ci[k] + span),
            ];
        }
        // Rows of cells along the fastest axis are contiguous in the sorted order.
        let [fa, ma, sa] = grid.order;
        let [slow, mid] = grid.strides();
        let (f0, f1) = (range[fa][0], range[fa][1] + 1);
        for cs in range[sa][0]..=range[sa][1] {
            for cm in range[ma][0]..=range[ma][1] {
                let row = cs * slow + cm * mid;
                let a = cell_start[row + f0] as usize;
                let b = cell_start[row + f1] as usize;
                let (lo, hi) = if fast_i {
                    (a, b)
                } else {
                    (a.max(i + 1), b.max(i + 1))
                };
                for (k, ((pj, &rj), &hj)) in pos[lo..hi]
                    .iter()
                    .zip(&rad[lo..hi])
                    .zip(&hal[lo..hi])
                    .enumerate()
                {
                    let j = lo + k;
                    let mine = if fast_i {
                        j != i && (j > i || !fast(j))
                    } else {
                        !fast(j)
                    };
                    let cut = ri + rj + (h_i + hj);
                    if mine && (pi - *pj).norm_sq() < cut * cut {
                        out.push(Kept {
                            x: j as u32,
                            src: keep(i, j),
                        });
                    }
                }
            }
        }
    });
    let roll = match keep_roll {
        Some(f) => {
            let mut r = Vec::with_capacity(slots.len());
            for i in 0..n {
                for e in &slots[first_start[i] as usize..first_start[i + 1] as usize] {
                    r.push(f(i, e.x as usize, e.src));
                }
            }
            r
        }
        None => Vec::new(),
    };
    let mut list = PairList {
        first_start,
        with_roll: keep_roll.is_some(),
        roll,
        chunk: chunk_size(n),
        search: Some(Search {
            span: Search::span(grid.size, r_max, h_max),
            grid,
            cell_start,
            built: n,
        }),
        levels: allow.levels.to_vec(),
        ..Default::default()
    };
    list.set_slots_kept(&slots, |i, e| disp(i, e.x as usize, e.src));
    list
}

/// Per-particle lists built in parallel over fixed blocks of particles and concatenated in
/// particle order (so the result is the same whatever the thread count): `fill(i, out)`
/// appends particle i's entries. Returns the entries and their CSR start offsets (n + 1).
pub fn build_rows<T: Send>(
    n: usize,
    fill: impl Fn(usize, &mut Vec<T>) + Sync,
) -> (Vec<T>, Vec<u32>) {
    const BLOCK: usize = 128;
    let blocks: Vec<(Vec<T>, Vec<u32>)> =
        team::run_shared((0..n.div_ceil(BLOCK)).collect(), |b, _: usize| {
            let lo = b * BLOCK;
            let hi = (lo + BLOCK).min(n);
            let mut out = Vec::new();
            let mut counts = Vec::with_capacity(hi - lo);
            for i in lo..hi {
                let before = out.len();
                fill(i, &mut out);
                counts.push((out.len() - before) as u32);
            }
            (out, counts)
        });
    let total: usize = blocks.iter().map(|b| b.0.len()).sum();
    let mut rows = Vec::with_capacity(total);
    let mut start = Vec::with_capacity(n + 1);
    start.push(0u32);
    for (entries, counts) in blocks {
        rows.extend(entries);
        for c in counts {
            let last = *start.last().unwrap_or(&0);
            start.push(last + c);
        }
    }
    (rows, start)
}

/// Split `s` into consecutive parts ending at `ends` (increasing, the last = `s.len()`).
pub fn split_parts<T>(mut s: &mut [T], ends: impl Iterator<Item = usize>) -> Vec<&mut [T]> {
    let mut out = Vec::new();
    let mut at = 0usize;
    for e in ends {
        let (a, b) = std::mem::take(&mut s).split_at_mut(e - at);
        out.push(a);
        s = b;
        at = e;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::particles::Kind;
    use crate::math::{D2, D3};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// `n` particles of the given radii (kinds drawn at random) in a box `side` long and
    /// high and 0.3 `side` deep: dense enough that most particles have partners.
    fn cloud<D: Dim>(n: usize, radii: &[f64], side: f64, seed: u64) -> (Vec<D::V>, Vec<u16>) {
        let mut r = ChaCha8Rng::seed_from_u64(seed);
        let species = (0..n)
            .map(|_| r.random_range(0..radii.len()) as u16)
            .collect();
        let pos = (0..n)
            .map(|_| {
                D::from3([
                    r.random_range(0.0..side),
                    r.random_range(0.0..side * 0.3),
                    r.random_range(0.0..side),
                ])
            })
            .collect();
        (pos, species)
    }

    /// Pairs (i, j) in order.
    type Pairs = Vec<(usize, u32)>;

    /// The built list as (i, j) in list order, and every pair within R_i + R_j + h_i + h_j
    /// by brute force, i < j in order: with every allowance skin/2 (`max_level` 0), or with
    /// random levels up to `max_level` (then both sorted, as (min, max)).
    fn lists<D: Dim>(radii: &[f64], side: f64, seed: u64, max_level: u8) -> (Pairs, Pairs) {
        let (pos, species) = cloud::<D>(3000, radii, side, seed);
        let kinds: Vec<Kind> = radii.iter().map(|&a| Kind::new::<D>(a, 1.0)).collect();
        let r_min = radii.iter().cloned().fold(f64::INFINITY, f64::min);
        let r_max = radii.iter().cloned().fold(0.0, f64::max);
        let skin = 0.2 * r_min;
        let mut r = ChaCha8Rng::seed_from_u64(seed + 100);
        let levels: Vec<u8> = if max_level > 0 {
            (0..pos.len())
                .map(|_| r.random_range(0..=max_level))
                .collect()
        } else {
            Vec::new()
        };
        let allow = Allowance {
            half: 0.5 * skin,
            levels: &[],
            max_level,
        };
        let grid = Grid::new::<D>(&pos, 2.0 * r_max + 2.0 * allow.max());
        // sorted by cell, as the engine keeps them (the levels with them)
        let perm = sort_by_cell::<D>(&grid, &pos);
        let pos: Vec<D::V> = perm.iter().map(|&k| pos[k as usize]).collect();
        let species: Vec<u16> = perm.iter().map(|&k| species[k as usize]).collect();
        let levels: Vec<u8> = if levels.is_empty() {
            levels
        } else {
            perm.iter().map(|&k| levels[k as usize]).collect()
        };
        let allow = Allowance {
            levels: &levels,
            ..allow
        };
        let radius = Radii {
            species: &species,
            kinds: &kinds,
        };
        let list = build_pairs::<D>(
            grid,
            &pos,
            radius,
            allow,
            |_, _| NONE,
            |_, _, _| D::V::zero(),
            None,
        );
        assert_eq!(list.levels, levels);
        let mut got = Vec::new();
        for i in 0..pos.len() {
            let row = list.first_start[i] as usize..list.first_start[i + 1] as usize;
            for sl in &list.slots[row] {
                let j = sl.j as usize;
                // a row holds the pairs after it, and a fast particle's also those of slow
                // particles before it
                let fast = |k: usize| levels.get(k).is_some_and(|&l| l > 0);
                assert!(
                    j > i || (j < i && fast(i) && !fast(j)),
                    "pair ({i}, {j}) in row {i}"
                );
                got.push((i.min(j), i.max(j) as u32));
            }
        }
        if max_level > 0 {
            // list order is row order; compare as sets (no pair twice)
            got.sort_unstable();
            let n = got.len();
            got.dedup();
            assert_eq!(got.len(), n, "a pair listed twice");
        }
        let mut want = Vec::new();
        for i in 0..pos.len() {
            for j in i + 1..pos.len() {
                let cut = radius.get(i) + radius.get(j) + allow.of(i) + allow.of(j);
                if (pos[i] - pos[j]).norm_sq() < cut * cut {
                    want.push((i, j as u32));
                }
            }
        }
        (got, want)
    }

    #[test]
    fn the_list_holds_every_pair_within_the_allowances_in_order() {
        for radii in [vec![1e-3], vec![1e-3, 1e-3 / 3.0]] {
            for max_level in [3, 15] {
                let (got, want) = lists::<D3>(&radii, 0.03, 9, max_level);
                assert_eq!(got, want, "3D, radii {radii:?}, levels to {max_level}");
                let (got, want) = lists::<D2>(&radii, 0.09, 10, max_level);
                assert_eq!(got, want, "planar, radii {radii:?}, levels to {max_level}");
            }
        }
    }

    /// A particle appended between builds must list a partner j that moved its whole
    /// allowance h_j away from it since the build: j may come back past its build
    /// position, 2 h_j in all, while the new particle moves its own h_i.
    #[test]
    fn an_appended_particle_lists_a_partner_that_may_come_back_twice_its_allowance() {
        let r = 1e-3;
        let kinds = vec![Kind::new::<D3>(r, 1.0)];
        let half = 0.1 * r;
        for (lj, li) in [(0u8, 0u8), (3, 0), (0, 3), (5, 2)] {
            let h = |l: u8| half * f64::from(1 + u32::from(l));
            let (h_j, h_i) = (h(lj), h(li));
            // j built at the origin, now moved h_j along −x; the new particle at x, with
            // a gap to j's current position just inside r_i + r_j + h_i + 2 h_j
            let built = vec![D3::from3([0.0, 0.0, 0.0])];
            let species = vec![0u16; 2];
            let radius = Radii {
                species: &species,
                kinds: &kinds,
            };
            let grid = Grid::new::<D3>(&built, 2.0 * r + 2.0 * h(5));
            let mut list = build_pairs::<D3>(
                grid,
                &built,
                Radii {
                    species: &species[..1],
                    kinds: &kinds,
                },
                Allowance {
                    half,
                    levels: &[lj],
                    max_level: 5,
                },
                |_, _| NONE,
                |_, _, _| <D3 as Dim>::V::zero(),
                None,
            );
            let xj = -h_j;
            let x = xj + 2.0 * r + h_i + 2.0 * h_j - 1e-3 * half;
            let pos = vec![D3::from3([xj, 0.0, 0.0]), D3::from3([x, 0.0, 0.0])];
            list.append_particle(&pos, radius, (half, 5), li, &[]);
            assert_eq!(
                list.slots.len(),
                1,
                "levels j {lj}, i {li}: the partner is not listed"
            );
            assert_eq!(list.levels, vec![lj, li]);
        }
    }

    #[test]
    fn the_list_holds_every_pair_within_reach_in_order() {
        // one size, Table 1's d_c/d_f = 3, and three sizes; 3D and planar
        for radii in [
            vec![1e-3],
            vec![1e-3, 1e-3 / 3.0],
            vec![1e-3, 0.2e-3, 0.5e-3],
        ] {
            let (got, want) = lists::<D3>(&radii, 0.03, 7, 0);
            assert!(want.len() > 3000, "{radii:?}: only {} pairs", want.len());
            assert_eq!(got, want, "3D, radii {radii:?}");
            let (got, want) = lists::<D2>(&radii, 0.09, 8, 0);
            assert!(
                want.len() > 1000,
                "{radii:?}: only {} planar pairs",
                want.len()
            );
            assert_eq!(got, want, "planar, radii {radii:?}");
        }
    }
}
