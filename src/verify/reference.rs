//! Stored references: raw frames, re-analysed every time.
//!
//! `reference/<case>/<engine>/` holds every seed's final frame as a gzip-compressed
//! heapseg CSV at full precision (`seed-<k>.csv.gz`, [`crate::frame::Frame::write_csv`]
//! round-trips bit for bit) and [`PROVENANCE_FILE`] (JSON, [`Provenance`]): the engine
//! version, the hash of the scene, the seeds, the command, the date, the machine and
//! per seed its particle accounting, run metrics and the SHA-256 of its frame. A
//! `PROVENANCE` text file says the same for people.
//!
//! [`load`] reads the frames and analyses them with today's analysis code; summary
//! statistics are derived, never stored as the truth. A frame that is missing, does not
//! match its SHA-256, does not decompress or does not parse is an input error naming
//! the file (exit 2).
//!
//! Older references hold only `summary.json` (an [`StoredReference`] ensemble summary
//! from the analysis code of their day); they are still read, as
//! [`Stored::Legacy`], and verify labels them "legacy summary, not re-analysed" until
//! they are regenerated.

use crate::analysis::ensemble::SeedRun;
use crate::analysis::heap;
use crate::engines::{Engine, RunMetrics};
use crate::error::{Error, Result};
use crate::frame::Frame;
use crate::scene::Scene;
use serde::{Deserialize, Serialize};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use super::StoredReference;

/// The machine-readable provenance of a stored reference (the index of its frames).
pub const PROVENANCE_FILE: &str = "provenance.json";
/// The legacy ensemble summary of an older reference.
pub const LEGACY_SUMMARY_FILE: &str = "summary.json";
/// Version of the [`Provenance`] layout.
pub const FORMAT: u32 = 1;

/// Where a reference was made.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Machine {
    pub arch: String,
    pub os: String,
    pub cores: usize,
    /// `model name` of /proc/cpuinfo, when there.
    #[serde(default)]
    pub cpu: String,
}

impl Machine {
    /// This machine.
    pub fn here() -> Self {
        let cpu = std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|t| {
                t.lines()
                    .find(|l| l.starts_with("model name"))
                    .and_then(|l| l.split_once(':'))
                    .map(|(_, v)| v.trim().to_string())
            })
            .unwrap_or_default();
        Self {
            arch: std::env::consts::ARCH.into(),
            os: std::env::consts::OS.into(),
            cores: super::ensemble::default_jobs(),
            cpu,
        }
    }
}

impl std::fmt::Display for Machine {
    /// `x86_64 linux (2 cores), AMD EPYC` (no CPU part when it is unknown).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} {} ({} cores)", self.arch, self.os, self.cores)?;
        if !self.cpu.is_empty() {
            write!(f, ", {}", self.cpu)?;
        }
        Ok(())
    }
}

/// One stored seed.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct StoredRun {
    pub seed: u64,
    /// The frame's file name in the reference directory.
    pub frame: String,
    /// SHA-256 of that file, lowercase hex.
    pub sha256: String,
    /// Particles the scene puts in (initial ones plus the seed's feed schedule).
    pub particles_fed: usize,
    /// Particles in the final frame.
    pub particles_final: usize,
    /// Particles fed but not in the final frame (outside the domain, never inserted).
    pub particles_removed: usize,
    /// The run's metrics as its engine reported them.
    pub metrics: RunMetrics,
}

/// A seed that did not make it into the reference, and why.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FailedSeed {
    pub seed: u64,
    pub reason: String,
}

/// `provenance.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Provenance {
    pub format: u32,
    pub case: String,
    pub engine: Engine,
    pub engine_version: String,
    /// [`Scene::content_hash`] of the case's scene (before seeding).
    pub scene_hash: String,
    /// [`Engine::input_fingerprint`] of the deck or script heapseg generated for the
    /// case's scene: verify uses the reference only while today's bridge writes the same
    /// input (a fixed bridge makes its old references stale). `None` for references made
    /// before it was recorded (2026-12-18) and for imported runs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub input_fingerprint: Option<String>,
    pub seeds: Vec<u64>,
    pub command: String,
    pub date: String,
    pub machine: Machine,
    pub runs: Vec<StoredRun>,
    #[serde(default)]
    pub failed: Vec<FailedSeed>,
    /// Anything else worth knowing (where imported runs came from).
    #[serde(default)]
    pub notes: Vec<String>,
    /// Runs made outside heapseg (`reference import`): the particles their code fed are
    /// not known, so `particles_fed` counts the particles in the frame and verify does
    /// not check the accounting.
    #[serde(default)]
    pub imported: bool,
}

/// A stored reference as found on disk.
#[derive(Debug, Clone)]
pub enum Stored {
    /// Frames with their provenance (re-analysed by [`load`]).
    Frames {
        dir: PathBuf,
        provenance: Provenance,
    },
    /// An older reference holding only an ensemble summary.
    Legacy(StoredReference),
}

impl Stored {
    pub fn scene_hash(&self) -> &str {
        match self {
            Stored::Frames { provenance, .. } => &provenance.scene_hash,
            Stored::Legacy(r) => &r.scene_hash,
        }
    }
}

/// The reference of `case` on `engine` under `root`, if any (frames first, else a legacy
/// summary). A provenance file that does not parse or is inconsistent is an input error
/// naming it; the frames themselves are read by [`load`].
pub fn find(root: &Path, case: &str, engine: Engine) -> Result<Option<Stored>> {
    let dir = super::reference_dir(root, case, engine);
    let p = dir.join(PROVENANCE_FILE);
    if p.exists() {
        let provenance = read_provenance(&p)?;
        return Ok(Some(Stored::Frames { dir, provenance }));
    }
    Ok(super::read_reference(root, case, engine)?.map(Stored::Legacy))
}

/// Read and check `provenance.json`.
pub fn read_provenance(p: &Path) -> Result<Provenance> {
    let text = crate::error::read_text(p)?;
    let file = p.display().to_string();
    let de = &mut serde_json::Deserializer::from_str(&text);
    let pr: Provenance = serde_path_to_error::deserialize(de).map_err(|e| Error::Parse {
        file: file.clone(),
        line: e.inner().line(),
        message: format!("{}: {}", e.path(), e.inner()),
    })?;
    let mut problems = Vec::new();
    if pr.format != FORMAT {
        problems.push(format!(
            "format = {}: this heapseg reads format {FORMAT}",
            pr.format
        ));
    }
    let listed: Vec<u64> = pr.runs.iter().map(|r| r.seed).collect();
    if listed != pr.seeds {
        problems.push(format!(
            "seeds = {:?} but runs hold seeds {listed:?}",
            pr.seeds
        ));
    }
    for (i, r) in pr.runs.iter().enumerate() {
        if r.frame.is_empty() || r.frame.contains('/') || r.frame.contains("..") {
            problems.push(format!(
                "runs[{i}].frame = {:?}: must be a file name in the reference directory",
                r.frame
            ));
        }
        if r.sha256.len() != 64 || !r.sha256.bytes().all(|b| b.is_ascii_hexdigit()) {
            problems.push(format!(
                "runs[{i}].sha256 = {:?}: must be 64 hex digits",
                r.sha256
            ));
        }
        if r.particles_removed != r.particles_fed.saturating_sub(r.particles_final) {
            problems.push(format!(
                "runs[{i}]: particles_removed = {} but particles_fed {} - particles_final {} = {}",
                r.particles_removed,
                r.particles_fed,
                r.particles_final,
                r.particles_fed.saturating_sub(r.particles_final)
            ));
        }
    }
    let mut sorted = pr.seeds.clone();
    sorted.sort_unstable();
    sorted.dedup();
    if sorted.len() != pr.seeds.len() {
        problems.push(format!("seeds = {:?}: duplicated seed", pr.seeds));
    }
    if !problems.is_empty() {
        return Err(Error::Invalid { file, problems });
    }
    Ok(pr)
}

/// SHA-256 of bytes, lowercase hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::Digest;
    sha2::Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// Read one stored frame: checked against its SHA-256, decompressed and parsed; every
/// problem an input error naming the file.
pub fn read_frame(dir: &Path, run: &StoredRun) -> Result<Frame> {
    let path = dir.join(&run.frame);
    let name = path.display().to_string();
    let bytes = std::fs::read(&path).map_err(|e| {
        Error::Input(format!(
            "{name}: cannot read this stored frame ({e}); it is listed in {}",
            dir.join(PROVENANCE_FILE).display()
        ))
    })?;
    let got = sha256_hex(&bytes);
    if got != run.sha256 {
        return Err(Error::Input(format!(
            "{name}: corrupted stored frame: its SHA-256 is {got}, {} says {} (regenerate the reference, or restore the file from git)",
            dir.join(PROVENANCE_FILE).display(),
            run.sha256
        )));
    }
    let mut text = String::new();
    flate2::read::GzDecoder::new(&bytes[..])
        .read_to_string(&mut text)
        .map_err(|e| Error::Input(format!("{name}: not a gzip-compressed CSV frame: {e}")))?;
    let frame = Frame::parse_csv(&text, &name)?;
    if frame.len() != run.particles_final {
        return Err(Error::Input(format!(
            "{name}: holds {} particles, {} says {}",
            frame.len(),
            dir.join(PROVENANCE_FILE).display(),
            run.particles_final
        )));
    }
    Ok(frame)
}

/// Every stored seed of a frames reference, its frame analysed by today's analysis code
/// against `scene` (the case's scene, seeded per run), in the stored order.
pub fn load(dir: &Path, provenance: &Provenance, scene: &Scene) -> Result<Vec<SeedRun>> {
    provenance
        .runs
        .iter()
        .map(|r| {
            let frame = read_frame(dir, r)?;
            let s = super::ensemble::seeded(scene, r.seed);
            let hm = heap::analyze(&frame, &s).map_err(|e| {
                Error::Run(format!(
                    "{}: today's analysis cannot analyse this stored frame: {e}",
                    dir.join(&r.frame).display()
                ))
            })?;
            let mut run = r.metrics.clone();
            run.particles = frame.len();
            Ok(SeedRun {
                seed: r.seed,
                run,
                heap: hm,
            })
        })
        .collect()
}

/// What a regeneration can keep of a stored reference instead of running it again.
#[derive(Debug, Default)]
pub struct Kept {
    /// The kept seeds with their stored metrics and frames, ordered by seed.
    pub runs: Vec<(u64, RunMetrics, Frame)>,
    /// The stored reference's notes, followed by one saying which seeds were kept from
    /// which reference (for the new provenance); empty when nothing is kept.
    pub notes: Vec<String>,
    /// Why stored seeds are run again (the reference differs, or a frame is unreadable);
    /// for the user, one line each.
    pub not_kept: Vec<String>,
}

/// The seeds among `seeds` that the stored frames reference of `case` on `engine`
/// under `root` holds from the same scene (`scene_hash`), the same deck or script
/// (`fingerprint`, [`Engine::input_fingerprint`]) and the same engine version
/// (`version`, the installed one): the external codes are deterministic, so running
/// such a seed again rewrites the same frame (LIGGGHTS and YADE seeds came out
/// byte-identical each time a reference was extended). An imported reference (a user's
/// own runs) and a legacy summary are never kept. Each kept frame is read and checked
/// like [`load`] does; one that fails is run again, with the reason in
/// [`Kept::not_kept`].
pub fn keepable(
    root: &Path,
    case: &str,
    engine: Engine,
    scene_hash: &str,
    fingerprint: Option<&str>,
    version: Option<&str>,
    seeds: &[u64],
) -> Result<Kept> {
    let mut k = Kept::default();
    let dir = super::reference_dir(root, case, engine);
    let provenance = match find(root, case, engine)? {
        None => return Ok(k),
        Some(Stored::Legacy(_)) => {
            k.not_kept.push(format!(
                "{}: a legacy summary (no frames): every seed runs",
                dir.display()
            ));
            return Ok(k);
        }
        Some(Stored::Frames { provenance, .. }) => provenance,
    };
    let differs = if provenance.imported {
        Some("it was imported from runs made elsewhere".to_string())
    } else if provenance.scene_hash != scene_hash {
        Some(format!(
            "its scene hash {} is not today's {scene_hash}",
            provenance.scene_hash
        ))
    } else if provenance.input_fingerprint.as_deref() != fingerprint || fingerprint.is_none() {
        Some(format!(
            "its {} input fingerprint {} is not today's {}",
            engine,
            provenance.input_fingerprint.as_deref().unwrap_or("(none)"),
            fingerprint.unwrap_or("(none)")
        ))
    } else if Some(provenance.engine_version.as_str()) != version {
        Some(format!(
            "it was made by {engine} {}, the installed one is {}",
            provenance.engine_version,
            version.unwrap_or("unknown")
        ))
    } else {
        None
    };
    let stored: Vec<&StoredRun> = provenance
        .runs
        .iter()
        .filter(|r| seeds.contains(&r.seed))
        .collect();
    if let Some(why) = differs {
        if !stored.is_empty() {
            k.not_kept
                .push(format!("{}: every seed runs again: {why}", dir.display()));
        }
        return Ok(k);
    }
    for r in stored {
        match read_frame(&dir, r) {
            Ok(f) => k.runs.push((r.seed, r.metrics.clone(), f)),
            Err(e) => k.not_kept.push(format!("seed {} runs again: {e}", r.seed)),
        }
    }
    k.runs.sort_by_key(|r| r.0);
    if !k.runs.is_empty() {
        k.notes = provenance.notes.clone();
        k.notes.push(format!(
            "seeds {:?} kept from the reference of {} (same scene, inputs and {engine} version; made by `{}` on {})",
            k.runs.iter().map(|r| r.0).collect::<Vec<_>>(),
            provenance.date,
            provenance.command,
            provenance.machine
        ));
    }
    Ok(k)
}

/// Particles `scene` with `seed` puts in: its initial particles plus the seed's feed
/// schedule ([`crate::model::feed`]).
pub fn particles_fed(scene: &Scene, seed: u64) -> usize {
    let s = super::ensemble::seeded(scene, seed);
    s.particles.len()
        + crate::model::feed::plan(&s)
            .map(|p| p.insertions.len())
            .unwrap_or(0)
}

/// What goes into a new reference besides its frames.
#[derive(Debug, Clone)]
pub struct NewReference {
    pub case: String,
    pub engine: Engine,
    pub engine_version: String,
    pub scene_hash: String,
    /// See [`Provenance::input_fingerprint`].
    pub input_fingerprint: Option<String>,
    pub command: String,
    pub date: String,
    pub failed: Vec<FailedSeed>,
    pub notes: Vec<String>,
    /// See [`Provenance::imported`].
    pub imported: bool,
}

/// Write a frames reference of `r.case` on `r.engine` under `root`: each `(seed, metrics,
/// frame)` as `seed-<k>.csv.gz`, then `provenance.json` and `PROVENANCE`. Written into a
/// scratch directory beside the target and swapped in at the end, so an interrupted
/// write never leaves a mix of old and new frames (a legacy `summary.json` goes with the
/// old directory). `scene` is the case's scene (for the particle accounting).
pub fn write(
    root: &Path,
    r: &NewReference,
    scene: &Scene,
    runs: &[(u64, RunMetrics, Frame)],
) -> Result<Provenance> {
    let dir = super::reference_dir(root, &r.case, r.engine);
    let parent = dir
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| root.to_path_buf());
    crate::output::ensure_dir(&parent)?;
    let tmp = parent.join(format!(".{}.new-{}", r.engine.name(), std::process::id()));
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).map_err(|e| Error::io(&tmp, e))?;
    }
    crate::output::ensure_dir(&tmp)?;
    let mut stored = Vec::with_capacity(runs.len());
    for (seed, metrics, frame) in runs {
        let name = format!("seed-{seed}.csv.gz");
        let csv = frame.to_csv_bytes()?;
        let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::best());
        gz.write_all(&csv)
            .map_err(|e| Error::io(tmp.join(&name), e))?;
        let bytes = gz.finish().map_err(|e| Error::io(tmp.join(&name), e))?;
        crate::output::write_atomic(tmp.join(&name), &bytes)?;
        let have = frame.len();
        let fed = if r.imported {
            have
        } else {
            particles_fed(scene, *seed)
        };
        stored.push(StoredRun {
            seed: *seed,
            frame: name,
            sha256: sha256_hex(&bytes),
            particles_fed: fed,
            particles_final: have,
            particles_removed: fed.saturating_sub(have),
            metrics: metrics.clone(),
        });
    }
    let p = Provenance {
        format: FORMAT,
        case: r.case.clone(),
        engine: r.engine,
        engine_version: r.engine_version.clone(),
        scene_hash: r.scene_hash.clone(),
        input_fingerprint: r.input_fingerprint.clone(),
        seeds: stored.iter().map(|s| s.seed).collect(),
        command: r.command.clone(),
        date: r.date.clone(),
        machine: Machine::here(),
        runs: stored,
        failed: r.failed.clone(),
        notes: r.notes.clone(),
        imported: r.imported,
    };
    crate::output::write_json(tmp.join(PROVENANCE_FILE), &p)?;
    crate::output::write_atomic(tmp.join("PROVENANCE"), provenance_text(&p).as_bytes())?;
    let old = parent.join(format!(".{}.old-{}", r.engine.name(), std::process::id()));
    if dir.exists() {
        std::fs::rename(&dir, &old).map_err(|e| Error::io(&dir, e))?;
    }
    std::fs::rename(&tmp, &dir).map_err(|e| Error::io(&dir, e))?;
    if old.exists() {
        std::fs::remove_dir_all(&old).map_err(|e| Error::io(&old, e))?;
    }
    Ok(p)
}

/// The `PROVENANCE` text of a frames reference.
pub fn provenance_text(p: &Provenance) -> String {
    let mut s = format!(
        "case: {}\nengine: {} {}\nscene hash: {}\nseeds: {:?}\ncommand: {}\ndate: {}\nmachine: {}\nformat: final frames, gzip-compressed heapseg CSV at full precision, re-analysed by verify (index: {PROVENANCE_FILE})\n",
        p.case, p.engine, p.engine_version, p.scene_hash, p.seeds, p.command, p.date, p.machine
    );
    s.push_str(
        "runs (seed: particles fed / in the final frame / removed; wall time; frame sha256):\n",
    );
    for r in &p.runs {
        s.push_str(&format!(
            "  {}: {} / {} / {}; {:.1} s; {} {}\n",
            r.seed,
            r.particles_fed,
            r.particles_final,
            r.particles_removed,
            r.metrics.wall_time_s,
            r.frame,
            r.sha256
        ));
    }
    for f in &p.failed {
        s.push_str(&format!(
            "failed, not stored: seed {}: {}\n",
            f.seed, f.reason
        ));
    }
    for n in &p.notes {
        s.push_str(&format!("{n}\n"));
    }
    s
}

/// The current UTC time, `YYYY-MM-DDTHH:MM:SSZ` (from `date -u`; empty when unavailable).
pub fn utc_now() -> String {
    std::process::Command::new("date")
        .arg("-u")
        .arg("+%Y-%m-%dT%H:%M:%SZ")
        .output()
        .ok()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_default()
}
