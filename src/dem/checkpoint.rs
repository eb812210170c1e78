//! Checkpoints of a native run: the complete state a [`Sim`] and the run loop of
//! [`crate::engines::native`] need to continue **bit for bit** as if never stopped.
//!
//! # File
//! `DIR/checkpoint.bin` ([`FILE_NAME`]), one file, replaced atomically (temporary file
//! beside it, then rename — [`crate::atomic`]) at every checkpoint, so a kill at any
//! moment leaves either the previous checkpoint or the new one, never a mixture. A flat
//! little-endian stream, no serde (every f64 is written as its IEEE bits, so `-0.0`,
//! subnormals and NaN payloads round-trip exactly):
//!
//! | part | content |
//! | --- | --- |
//! | magic | `HSEGCKPT` (8 bytes) |
//! | format | [`FORMAT_VERSION`] (u32) |
//! | header | crate version, [`scene_hash`], scene name, dimension, time, step |
//! | fingerprint | SHA-256 of the time step, skin, largest allowance level, cell size, species and wall counts and the whole feed schedule |
//! | state | counters, particle arrays, pair list, wall list, allowance levels, cell grid, run progress |
//! | checksum | SHA-256 of everything before it (32 bytes) |
//!
//! Integers that count things are LEB128 varints; indices are u32; reals are f64 bits.
//! A file is refused (exit 2, naming the file and the reason) when it is not a
//! checkpoint, has another format version, fails its checksum (truncated, corrupted), was
//! written by another heapseg version, for another scene ([`scene_hash`]: the scene after
//! `--set` overrides, without `run.checkpoint_interval`, which changes nothing in a
//! result), or its fingerprint differs (same version, but a build that derives another
//! time step or feed schedule from the scene). Decoding checks every length against the
//! bytes left and every index against its array, so no file makes it panic.
//!
//! # What is in it
//! - Particles, in their current index order: id, species, position, velocity, angular
//!   velocity, force and torque of the last force pass (the next step's first kick uses
//!   them), position at the last neighbour-list build, the `touched` flag (the tank reads
//!   it).
//! - The pair list exactly as it is: per particle its partners in list order and each
//!   pair's contact history (touching, tangential spring, `epsd` rolling spring), the
//!   chunk size; the wall list with its history; each particle's allowance level (when
//!   `run.skin_max` > 1: the rebuild test reads them); the cell grid of the last build and how
//!   many particles it covers (those inserted since are searched linearly). The pair
//!   order *is* the summation order of the chunked force pass, so it is stored, not
//!   rebuilt: a rebuild at the resume point would reorder the particles and the sums.
//! - Feed position (next schedule entry, the queue of blocked entries), the tank offset,
//!   insertion retry and drop counts, the next particle id, the removed count, the
//!   rebuild count, the energy brought in (for the energy check), the time, step and
//!   particle-step counters, the moving walls' displacement at the last build.
//! - Run progress ([`Progress`]): frame index, time of the last frame, next output and
//!   kinetic-energy sample times, the kinetic-energy samples so far, the `.pvd` list.
//!
//! # What is not, and why that is exact
//! - Derived from the scene when the [`Sim`] is set up again: contact parameters, walls,
//!   time step, the feed schedule (a pure function of the scene and `run.seed`: there is
//!   no random state left at run time), each particle's radius, mass and inertia (the
//!   same arithmetic on the same inputs, so the same bits). The fingerprint guards the
//!   schedule and the time step.
//! - Recomputed from stored data with the same code: the cross-chunk pair index
//!   ([`crate::dem::neighbor::PairList::index_cross`], a function of the stored list) and
//!   the cells' start offsets (from the stored build positions and grid).
//! - Scratch overwritten before it is read: the predicted velocities (set by the
//!   kick–drift of every step), the cross-chunk outputs and the CDT sums (set by every
//!   force pass).
//! - Diagnostics: the stage timers start at zero; the last good frame (written only when
//!   a run goes unstable) restarts as the state at the checkpoint.
//!
//! Nothing depends on the thread count (see [`crate::dem::neighbor`]), so a run stopped
//! with one thread count and resumed with another ends in the same bits.

use super::contact::history::ContactState;
use super::neighbor::{Grid, PairList, Search};
use super::particles::{NewParticle, Particles};
use super::sim::Sim;
use crate::error::{Error, Result};
use crate::math::{Dim, Vector};
use crate::model::Model;
use crate::scene::Scene;
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};

/// The checkpoint's name in a run's output directory.
pub const FILE_NAME: &str = "checkpoint.bin";
/// Version of the layout above; bumped on any change.
pub const FORMAT_VERSION: u32 = 2;
const MAGIC: &[u8; 8] = b"HSEGCKPT";

/// `DIR/checkpoint.bin`.
pub fn path_in(dir: &Path) -> PathBuf {
    dir.join(FILE_NAME)
}

/// The run loop's bookkeeping (outputs and energy samples) kept with the state.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Progress {
    /// Index of the next frame file.
    pub frame_index: u64,
    /// Time of the last frame written (NaN: none yet).
    pub last_written: f64,
    /// Time of the next frame output.
    pub next_out: f64,
    /// Time of the next kinetic-energy sample.
    pub next_sample: f64,
    /// (time, kinetic energy) samples so far.
    pub kinetic_energy: Vec<(f64, f64)>,
    /// The `.pvd` series so far: (time, file relative to the output directory).
    pub pvd: Vec<(f64, String)>,
}

/// The hash a checkpoint is checked against: [`Scene::content_hash`] of the scene without
/// `run.checkpoint_interval` (how often checkpoints are written changes no result, so a
/// run may be resumed with another interval).
pub fn scene_hash(scene: &Scene) -> String {
    let mut s = scene.clone();
    s.run.checkpoint_interval = None;
    s.content_hash()
}

/// What a checkpoint says about itself (read from its header).
#[derive(Debug, Clone, PartialEq)]
pub struct Info {
    pub crate_version: String,
    pub scene_hash: String,
    pub scene_name: String,
    pub dimension: u8,
    pub time: f64,
    pub steps: u64,
}

// ---------------------------------------------------------------------------------------
// Encoding.

struct Enc {
    b: Vec<u8>,
}

impl Enc {
    fn u8(&mut self, v: u8) {
        self.b.push(v);
    }
    fn u32(&mut self, v: u32) {
        self.b.extend_from_slice(&v.to_le_bytes());
    }
    fn u64(&mut self, v: u64) {
        self.b.extend_from_slice(&v.to_le_bytes());
    }
    fn var(&mut self, mut v: u64) {
        loop {
            let byte = (v & 0x7f) as u8;
            v >>= 7;
            if v == 0 {
                self.b.push(byte);
                return;
            }
            self.b.push(byte | 0x80);
        }
    }
    fn f64(&mut self, v: f64) {
        self.u64(v.to_bits());
    }
    fn str(&mut self, s: &str) {
        self.var(s.len() as u64);
        self.b.extend_from_slice(s.as_bytes());
    }
    fn v<D: Dim>(&mut self, v: D::V) {
        let a = D::to3(v, 0.0);
        if D::DIM == 3 {
            a.iter().for_each(|&x| self.f64(x));
        } else {
            self.f64(a[0]);
            self.f64(a[2]);
        }
    }
    fn a<D: Dim>(&mut self, w: D::A) {
        let a = D::ang_to3(w);
        if D::DIM == 3 {
            a.iter().for_each(|&x| self.f64(x));
        } else {
            self.f64(a[1]);
        }
    }
    /// Contact state: a tag (bit 0 touching, bit 1 spring stored, bit 2 rolling spring
    /// stored), then the vectors whose bits are not all zero.
    fn state<D: Dim>(&mut self, s: &ContactState<D>, r: D::A) {
        let disp = !bits_zero(&D::to3(s.disp, 0.0));
        let roll = !bits_zero(&D::ang_to3(r));
        self.u8(u8::from(s.touching) | (u8::from(disp) << 1) | (u8::from(roll) << 2));
        if disp {
            self.v::<D>(s.disp);
        }
        if roll {
            self.a::<D>(r);
        }
    }
}

fn bits_zero(a: &[f64; 3]) -> bool {
    a.iter().all(|x| x.to_bits() == 0)
}

// ---------------------------------------------------------------------------------------
// Decoding: every read checks the bytes left; errors are plain text, wrapped with the file.

struct Dec<'a> {
    b: &'a [u8],
    at: usize,
}

type R<T> = std::result::Result<T, String>;

impl<'a> Dec<'a> {
    fn take(&mut self, n: usize) -> R<&'a [u8]> {
        if self.b.len() - self.at < n {
            return Err(format!(
                "ends early (at byte {} of {}, {n} more needed)",
                self.at,
                self.b.len()
            ));
        }
        let s = &self.b[self.at..self.at + n];
        self.at += n;
        Ok(s)
    }
    fn left(&self) -> usize {
        self.b.len() - self.at
    }
    fn u8(&mut self) -> R<u8> {
        Ok(self.take(1)?[0])
    }
    fn u32(&mut self) -> R<u32> {
        let mut a = [0u8; 4];
        a.copy_from_slice(self.take(4)?);
        Ok(u32::from_le_bytes(a))
    }
    fn u64(&mut self) -> R<u64> {
        let mut a = [0u8; 8];
        a.copy_from_slice(self.take(8)?);
        Ok(u64::from_le_bytes(a))
    }
    fn var(&mut self) -> R<u64> {
        let mut v = 0u64;
        for k in 0..10 {
            let byte = self.u8()?;
            v |= u64::from(byte & 0x7f) << (7 * k);
            if byte & 0x80 == 0 {
                return Ok(v);
            }
        }
        Err(format!("bad varint at byte {}", self.at))
    }
    /// A count of items of at least `min_bytes` each: at most what the bytes left hold.
    fn count(&mut self, what: &str, min_bytes: usize) -> R<usize> {
        let n = self.var()?;
        if n > (self.left() / min_bytes.max(1)) as u64 {
            return Err(format!(
                "{what}: {n} entries cannot fit in the {} bytes left",
                self.left()
            ));
        }
        Ok(n as usize)
    }
    fn f64(&mut self) -> R<f64> {
        Ok(f64::from_bits(self.u64()?))
    }
    fn str(&mut self) -> R<String> {
        let n = self.count("string", 1)?;
        String::from_utf8(self.take(n)?.to_vec()).map_err(|_| "a string is not UTF-8".into())
    }
    fn v<D: Dim>(&mut self) -> R<D::V> {
        Ok(if D::DIM == 3 {
            D::from3([self.f64()?, self.f64()?, self.f64()?])
        } else {
            let x = self.f64()?;
            D::from3([x, 0.0, self.f64()?])
        })
    }
    fn a<D: Dim>(&mut self) -> R<D::A> {
        Ok(if D::DIM == 3 {
            D::ang_from3([self.f64()?, self.f64()?, self.f64()?])
        } else {
            D::ang_from3([0.0, self.f64()?, 0.0])
        })
    }
    /// A contact state and its rolling spring.
    fn state<D: Dim>(&mut self) -> R<(ContactState<D>, D::A)> {
        let tag = self.u8()?;
        if tag > 7 {
            return Err(format!("bad contact tag {tag} at byte {}", self.at - 1));
        }
        let state = ContactState {
            touching: tag & 1 != 0,
            disp: if tag & 2 != 0 {
                self.v::<D>()?
            } else {
                D::V::zero()
            },
        };
        let roll = if tag & 4 != 0 {
            self.a::<D>()?
        } else {
            D::A::zero()
        };
        Ok((state, roll))
    }
    fn index(&mut self, what: &str, limit: usize) -> R<u32> {
        let k = self.u32()?;
        if k as usize >= limit {
            return Err(format!("{what} {k} out of range (< {limit})"));
        }
        Ok(k)
    }
}

// ---------------------------------------------------------------------------------------

/// SHA-256 of what a resumed run re-derives from the scene and must find unchanged.
fn fingerprint<D: Dim>(sim: &Sim<D>) -> [u8; 32] {
    let mut e = Enc { b: Vec::new() };
    e.u8(D::DIM as u8);
    e.f64(sim.dt);
    e.f64(sim.skin);
    e.u8(sim.max_level);
    e.f64(sim.cell_min);
    e.var(sim.ns as u64);
    e.var(sim.walls.len() as u64);
    e.var(sim.feed.len() as u64);
    e.var(sim.feed_postponed as u64);
    e.var(sim.feed_dropped as u64);
    // size classes only where a species has several (a monodisperse scene keeps the
    // fingerprint it had before size classes existed)
    let classes = sim.ns != sim.kind_base.len();
    for ins in &sim.feed {
        e.f64(ins.time);
        e.var(ins.species as u64);
        if classes {
            e.var(ins.class as u64);
        }
        ins.position.iter().for_each(|&x| e.f64(x));
        ins.velocity.iter().for_each(|&x| e.f64(x));
    }
    Sha256::digest(&e.b).into()
}

/// The checkpoint of `sim` and `progress` as bytes.
pub fn encode<D: Dim>(sim: &Sim<D>, progress: &Progress) -> Vec<u8> {
    debug_assert!(sim.predrift.is_none(), "checkpoint of a state mid-step");
    let n = sim.p.len();
    let pairs = &sim.pairs;
    let mut e = Enc {
        b: Vec::with_capacity(64 + n * 200 + pairs.slots.len() * 12),
    };
    e.b.extend_from_slice(MAGIC);
    e.u32(FORMAT_VERSION);
    e.str(env!("CARGO_PKG_VERSION"));
    e.str(&scene_hash(&sim.scene));
    e.str(&sim.scene.name);
    e.u8(D::DIM as u8);
    e.f64(sim.time);
    e.u64(sim.steps);
    e.b.extend_from_slice(&fingerprint(sim));
    // Counters.
    e.u64(sim.particle_steps);
    e.f64(sim.wall_disp_at_build);
    e.var(sim.feed_next as u64);
    e.var(sim.pending.len() as u64);
    sim.pending.iter().for_each(|&k| e.var(k as u64));
    e.var(sim.inserted as u64);
    e.var(sim.insert_retries);
    e.var(sim.insert_dropped as u64);
    e.f64(sim.tank_offset);
    e.var(sim.next_id);
    e.var(sim.removed as u64);
    e.var(sim.rebuilds);
    e.f64(sim.energy_in);
    // Particles, array by array.
    let p = &sim.p;
    e.var(n as u64);
    p.id.iter().for_each(|&x| e.var(u64::from(x)));
    p.species.iter().for_each(|&x| e.var(u64::from(x)));
    p.pos.iter().for_each(|&x| e.v::<D>(x));
    p.vel.iter().for_each(|&x| e.v::<D>(x));
    p.omega.iter().for_each(|&x| e.a::<D>(x));
    p.force.iter().for_each(|&x| e.v::<D>(x));
    p.torque.iter().for_each(|&x| e.a::<D>(x));
    p.pos_at_build.iter().for_each(|&x| e.v::<D>(x));
    p.touched.iter().for_each(|&x| e.u8(u8::from(x)));
    // Pair list: per particle its row length, then the rows in list order.
    e.var(pairs.chunk as u64);
    for i in 0..n {
        e.var(u64::from(pairs.first_start[i + 1] - pairs.first_start[i]));
    }
    let roll = |v: &[D::A], k: usize| if pairs.with_roll { v[k] } else { D::A::zero() };
    for i in 0..n {
        for k in pairs.first_start[i] as usize..pairs.first_start[i + 1] as usize {
            e.u32(pairs.slots[k].j);
            e.state::<D>(&pairs.state_at(i, k), roll(&pairs.roll, k));
        }
    }
    for i in 0..n {
        e.var(u64::from(pairs.wall_start[i + 1] - pairs.wall_start[i]));
    }
    for i in 0..n {
        for k in pairs.wall_start[i] as usize..pairs.wall_start[i + 1] as usize {
            e.u32(pairs.walls[k].w);
            e.state::<D>(&pairs.wall_state_at(i, k), roll(&pairs.wall_roll, k));
        }
    }
    // Allowance levels (none when the scene gives every particle the same skin).
    if sim.max_level > 0 {
        pairs.levels.iter().for_each(|&l| e.u8(l));
    }
    match &pairs.search {
        Some(s) => {
            e.u8(1);
            s.grid.origin.iter().for_each(|&x| e.f64(x));
            e.f64(s.grid.size);
            s.grid.dims.iter().for_each(|&d| e.var(d as u64));
            e.var(s.built as u64);
        }
        None => e.u8(0),
    }
    // Run progress.
    e.var(progress.frame_index);
    e.f64(progress.last_written);
    e.f64(progress.next_out);
    e.f64(progress.next_sample);
    e.var(progress.kinetic_energy.len() as u64);
    for &(t, k) in &progress.kinetic_energy {
        e.f64(t);
        e.f64(k);
    }
    e.var(progress.pvd.len() as u64);
    for (t, name) in &progress.pvd {
        e.f64(*t);
        e.str(name);
    }
    let sum: [u8; 32] = Sha256::digest(&e.b).into();
    e.b.extend_from_slice(&sum);
    e.b
}

/// Write the checkpoint of `sim` to `path` atomically; returns its size in bytes.
pub fn save<D: Dim>(path: &Path, sim: &Sim<D>, progress: &Progress) -> Result<usize> {
    let bytes = encode(sim, progress);
    crate::atomic::write_atomic(path, &bytes)?;
    Ok(bytes.len())
}

fn refuse(file: &Path, why: impl std::fmt::Display) -> Error {
    Error::Input(format!(
        "{}: cannot resume from this checkpoint: {why}",
        file.display()
    ))
}

/// Check the envelope (magic, format version, checksum) and read the header.
fn open<'a>(file: &Path, bytes: &'a [u8]) -> Result<(Info, Dec<'a>)> {
    if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
        let why = if bytes.len() < MAGIC.len() && MAGIC.starts_with(bytes) {
            format!("truncated ({} bytes)", bytes.len())
        } else {
            "not a heapseg checkpoint (no HSEGCKPT header)".into()
        };
        return Err(refuse(file, why));
    }
    let mut d = Dec {
        b: bytes,
        at: MAGIC.len(),
    };
    let version = d
        .u32()
        .map_err(|e| refuse(file, format!("truncated: {e}")))?;
    if version != FORMAT_VERSION {
        return Err(refuse(
            file,
            format!(
                "checkpoint format version {version}; this heapseg ({}) reads version {FORMAT_VERSION}",
                env!("CARGO_PKG_VERSION")
            ),
        ));
    }
    if bytes.len() < d.at + 32 {
        return Err(refuse(file, format!("truncated ({} bytes)", bytes.len())));
    }
    let (body, sum) = bytes.split_at(bytes.len() - 32);
    if Sha256::digest(body).as_slice() != sum {
        return Err(refuse(
            file,
            format!(
                "corrupted or truncated ({} bytes; its SHA-256 checksum does not match)",
                bytes.len()
            ),
        ));
    }
    d.b = body;
    let header = (|| -> R<Info> {
        Ok(Info {
            crate_version: d.str()?,
            scene_hash: d.str()?,
            scene_name: d.str()?,
            dimension: d.u8()?,
            time: d.f64()?,
            steps: d.u64()?,
        })
    })()
    .map_err(|e| refuse(file, format!("corrupted header: {e}")))?;
    Ok((header, d))
}

/// Read the header of the checkpoint at `path` (after checking its envelope).
pub fn info(path: &Path) -> Result<Info> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    open(path, &bytes).map(|(i, _)| i)
}

/// Set up `scene` again and restore the checkpoint at `path` into it.
pub fn load<D: Dim>(path: &Path, scene: &Scene) -> Result<(Sim<D>, Progress)> {
    load_with_model(path, scene, &Model::new(scene)?)
}

/// [`load`] with the scene's [`Model`] already derived.
pub fn load_with_model<D: Dim>(
    path: &Path,
    scene: &Scene,
    model: &Model,
) -> Result<(Sim<D>, Progress)> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    decode_with_model(path, &bytes, scene, model)
}

/// [`load`] from bytes (`file` names them in errors).
pub fn decode<D: Dim>(file: &Path, bytes: &[u8], scene: &Scene) -> Result<(Sim<D>, Progress)> {
    decode_with_model(file, bytes, scene, &Model::new(scene)?)
}

/// [`decode`] with the scene's [`Model`] already derived.
pub fn decode_with_model<D: Dim>(
    file: &Path,
    bytes: &[u8],
    scene: &Scene,
    model: &Model,
) -> Result<(Sim<D>, Progress)> {
    let (info, mut d) = open(file, bytes)?;
    let ours = env!("CARGO_PKG_VERSION");
    if info.crate_version != ours {
        return Err(refuse(
            file,
            format!(
                "written by heapseg {}, this is heapseg {ours}; run the scene again without --resume",
                info.crate_version
            ),
        ));
    }
    let hash = scene_hash(scene);
    if info.scene_hash != hash {
        return Err(refuse(
            file,
            format!(
                "written for another scene (\"{}\", hash {}…), not this one (\"{}\", hash {}…); a checkpoint resumes only the scene, with the same --set overrides, that wrote it",
                info.scene_name,
                &info.scene_hash.get(..12).unwrap_or(&info.scene_hash),
                scene.name,
                &hash[..12]
            ),
        ));
    }
    if usize::from(info.dimension) != D::DIM {
        return Err(refuse(
            file,
            format!("dimension {}, the scene's is {}", info.dimension, D::DIM),
        ));
    }
    let mut sim = Sim::<D>::with_model(scene, model)?;
    let fp = d
        .take(32)
        .map_err(|e| refuse(file, format!("corrupted: {e}")))?;
    if fp != fingerprint(&sim) {
        return Err(refuse(
            file,
            "this build of heapseg derives another time step or feed schedule from the scene than the one that wrote it; run the scene again without --resume",
        ));
    }
    let progress =
        restore(&mut sim, &mut d, &info).map_err(|e| refuse(file, format!("corrupted: {e}")))?;
    if d.left() != 0 {
        return Err(refuse(
            file,
            format!("corrupted: {} bytes after the end of the state", d.left()),
        ));
    }
    Ok((sim, progress))
}

/// Overwrite the freshly set-up `sim` with the state in `d`.
fn restore<D: Dim>(sim: &mut Sim<D>, d: &mut Dec, info: &Info) -> R<Progress> {
    let nfeed = sim.feed.len();
    sim.time = info.time;
    sim.steps = info.steps;
    sim.particle_steps = d.u64()?;
    sim.wall_disp_at_build = d.f64()?;
    sim.feed_next = d.var()? as usize;
    if sim.feed_next > nfeed {
        return Err(format!(
            "feed position {} beyond the schedule's {nfeed} entries",
            sim.feed_next
        ));
    }
    let np = d.count("pending feed entries", 1)?;
    sim.pending = (0..np)
        .map(|_| {
            let k = d.var()? as usize;
            if k >= nfeed {
                return Err(format!("pending feed entry {k} out of range (< {nfeed})"));
            }
            Ok(k)
        })
        .collect::<R<_>>()?;
    sim.inserted = d.var()? as usize;
    sim.insert_retries = d.var()?;
    sim.insert_dropped = d.var()? as usize;
    sim.tank_offset = d.f64()?;
    sim.next_id = d.var()?;
    sim.removed = d.var()? as usize;
    sim.rebuilds = d.var()?;
    sim.energy_in = d.f64()?;
    // Counters that only ever count up by one per step, insertion or try: consistent
    // with each other (so none can overflow later), and the time is steps × Δt exactly.
    let steps = sim.steps;
    let ids_max = (sim.scene.particles.len() + nfeed) as u64;
    let bounded = [
        (
            "time",
            (steps as f64 * sim.dt).to_bits() == sim.time.to_bits(),
        ),
        ("rebuild count", sim.rebuilds <= steps + 1),
        ("next particle id", sim.next_id <= ids_max),
        ("inserted count", sim.inserted <= nfeed),
        ("dropped count", sim.insert_dropped <= nfeed),
        ("removed count", sim.removed as u64 <= sim.next_id),
        (
            "insertion retries",
            sim.insert_retries <= steps.saturating_mul(nfeed as u64),
        ),
        (
            "particle-step count",
            sim.particle_steps <= steps.saturating_mul(ids_max),
        ),
    ];
    if let Some((what, _)) = bounded.iter().find(|(_, ok)| !ok) {
        return Err(format!("{what} inconsistent with step {steps}"));
    }
    // Particles.
    let vb = 8 * D::DIM;
    let n = d.count("particles", 1 + 1 + vb)?;
    if n > u32::MAX as usize {
        return Err(format!("{n} particles: more than an index holds"));
    }
    let ids: Vec<u32> = (0..n)
        .map(|_| {
            let id = d.var()?;
            if id >= sim.next_id {
                return Err(format!(
                    "particle id {id} not below the next id {}",
                    sim.next_id
                ));
            }
            u32::try_from(id).map_err(|_| format!("particle id {id}: above u32::MAX"))
        })
        .collect::<R<_>>()?;
    let ns = sim.ns;
    let species: Vec<u16> = (0..n)
        .map(|_| {
            let s = d.var()?;
            if s >= ns as u64 {
                return Err(format!("species {s} out of range (< {ns})"));
            }
            Ok(s as u16)
        })
        .collect::<R<_>>()?;
    let vs = |d: &mut Dec| -> R<Vec<D::V>> { (0..n).map(|_| d.v::<D>()).collect() };
    let as_ = |d: &mut Dec| -> R<Vec<D::A>> { (0..n).map(|_| d.a::<D>()).collect() };
    let pos = vs(d)?;
    let vel = vs(d)?;
    let omega = as_(d)?;
    let force = vs(d)?;
    let torque = as_(d)?;
    let pos_at_build = vs(d)?;
    let touched: Vec<bool> = (0..n)
        .map(|_| match d.u8()? {
            0 => Ok(false),
            1 => Ok(true),
            b => Err(format!("bad flag {b}")),
        })
        .collect::<R<_>>()?;
    let mut p = Particles::<D>::new(sim.any_cdt, sim.p.kinds.clone());
    p.reserve_exact(n);
    for i in 0..n {
        let (radius, mass) = sim
            .species_props(species[i] as usize)
            .map_err(|e| e.to_string())?;
        p.push(NewParticle {
            id: ids[i],
            species: species[i],
            radius,
            mass,
            pos: pos[i],
            vel: vel[i],
            omega: omega[i],
        });
    }
    p.force = force;
    p.torque = torque;
    p.pos_at_build = pos_at_build;
    p.touched = touched;
    // Pair and wall lists.
    let chunk = d.var()? as usize;
    if chunk == 0 || chunk > u32::MAX as usize {
        return Err(format!("chunk size {chunk}"));
    }
    let rows = |d: &mut Dec, what: &str| -> R<Vec<u32>> {
        let mut start = Vec::with_capacity(n + 1);
        start.push(0u32);
        let mut total = 0u64;
        for _ in 0..n {
            total = total.saturating_add(d.var()?);
            // each entry takes at least 5 bytes (index and tag)
            if total > (d.left() / 5) as u64 || total > u64::from(u32::MAX) {
                return Err(format!("{what}: more entries than the bytes left hold"));
            }
            start.push(total as u32);
        }
        Ok(start)
    };
    let first_start = rows(d, "pair list")?;
    let npairs = first_start[n] as usize;
    let mut slots = Vec::with_capacity(npairs);
    let with_roll = sim.any_epsd;
    let mut roll = Vec::new();
    for _ in 0..npairs {
        let j = d.index("pair partner", n)?;
        let (state, r) = d.state::<D>()?;
        slots.push((j, state));
        if with_roll {
            roll.push(r);
        }
    }
    let wall_start = rows(d, "wall list")?;
    let nw = sim.walls.len();
    let mut walls = Vec::with_capacity(wall_start[n] as usize);
    let mut wall_roll = Vec::new();
    for _ in 0..wall_start[n] {
        let w = d.index("wall", nw)?;
        let (state, r) = d.state::<D>()?;
        walls.push((w, state));
        if with_roll {
            wall_roll.push(r);
        }
    }
    let levels = if sim.max_level > 0 {
        (0..n)
            .map(|_| {
                let l = d.u8()?;
                if l > sim.max_level {
                    return Err(format!(
                        "allowance level {l} above the scene's largest, {}",
                        sim.max_level
                    ));
                }
                Ok(l)
            })
            .collect::<R<Vec<u8>>>()?
    } else {
        Vec::new()
    };
    let search = match d.u8()? {
        0 => None,
        1 => {
            let origin = [d.f64()?, d.f64()?, d.f64()?];
            let size = d.f64()?;
            let dims = [d.var()? as usize, d.var()? as usize, d.var()? as usize];
            let built = d.var()? as usize;
            if built > n {
                return Err(format!("cell grid covers {built} of {n} particles"));
            }
            let cells = dims
                .iter()
                .try_fold(1usize, |a, &k| a.checked_mul(k).filter(|_| k >= 1));
            let limit = 4 * built + 64;
            let Some(cells) = cells.filter(|&c| c <= limit) else {
                return Err(format!(
                    "cell grid {dims:?}: not a grid for {built} particles"
                ));
            };
            // (components from DIM on are unused: infinite in a planar grid)
            if !(size.is_finite() && size > 0.0) || origin[..D::DIM].iter().any(|x| !x.is_finite())
            {
                return Err(format!("cell grid size {size}, origin {origin:?}"));
            }
            let grid = Grid::with_dims::<D>(origin, size, dims);
            // The cells' start offsets, from the build positions (sorted by cell then).
            let mut cell_start = vec![0u32; cells + 1];
            let mut last = 0usize;
            for x in &p.pos_at_build[..built] {
                let c = grid.linear(grid.cell_coords::<D>(x));
                if c < last {
                    return Err("particles are not in cell order of their build".into());
                }
                last = c;
                cell_start[c + 1] += 1;
            }
            for c in 1..cell_start.len() {
                cell_start[c] += cell_start[c - 1];
            }
            // the span of the build, from the same radii and largest allowance
            let r_max = (0..built).map(|i| p.radius(i)).fold(0.0, f64::max);
            let h_max = sim.allow(&[]).max();
            Some(Search {
                span: Search::span(grid.size, r_max, h_max),
                grid,
                cell_start,
                built,
            })
        }
        b => return Err(format!("bad flag {b}")),
    };
    let mut list = PairList {
        first_start,
        chunk,
        with_roll,
        roll,
        wall_roll,
        search,
        levels,
        ..Default::default()
    };
    list.set_slots(slots);
    list.set_walls(walls, wall_start);
    sim.p = p;
    sim.pairs = list;
    sim.last_good = sim.frame();
    // Run progress.
    let frame_index = d.var()?;
    if frame_index > steps + 2 {
        return Err(format!("frame index {frame_index} after {steps} steps"));
    }
    let last_written = d.f64()?;
    let next_out = d.f64()?;
    let next_sample = d.f64()?;
    let nk = d.count("kinetic-energy samples", 16)?;
    let kinetic_energy = (0..nk)
        .map(|_| Ok((d.f64()?, d.f64()?)))
        .collect::<R<_>>()?;
    let nv = d.count("pvd entries", 9)?;
    let pvd = (0..nv)
        .map(|_| Ok((d.f64()?, d.str()?)))
        .collect::<R<_>>()?;
    Ok(Progress {
        frame_index,
        last_written,
        next_out,
        next_sample,
        kinetic_energy,
        pvd,
    })
}
