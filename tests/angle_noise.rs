//! The measurement behind `docs/measured/angle-noise.md`: the seed-to-seed spread of the
//! angle of repose (and packing) of the built-in repose cases, per engine, with today's
//! estimator ([`heapseg::analysis::heap`]) and with candidate estimators on the same
//! frames, and the paired (per-seed difference) interval against Welch's.
//!
//! Ignored (it needs a verify run's native frames, which are not stored in the repo):
//!
//! ```text
//! heapseg verify repose-slot-ci-mu0.1 repose-slot-ci-mu0.3 repose-slot-ci-mu0.5 \
//!     --seeds 5 --out DIR          # or any `heapseg verify --seeds 5` output
//! HEAPSEG_VERIFY_RUN=DIR cargo test --test angle_noise -- --ignored --nocapture
//! ```
//!
//! The LIGGGHTS and YADE frames are the stored references (`reference/<case>/<engine>/`,
//! 5 seeds each); the native frames are `DIR/<case>/native/seed-<k>/final.csv`, checked
//! against the seeded scene's hash (native runs are deterministic, so any verify run at
//! the same scene hash has the same frames). Nothing here runs a simulation.

use heapseg::analysis::equivalence::{self, Verdict};
use heapseg::analysis::heap::{self, HeapSettings, Surface};
use heapseg::engines::Engine;
use heapseg::frame::Frame;
use heapseg::scene::Scene;
use heapseg::verify::{self, reference};
use std::path::{Path, PathBuf};

const ENGINES: [&str; 3] = ["native", "liggghts", "yade"];
/// The angle margin of `verify` (degrees).
const MARGIN: f64 = 2.0;

struct Sample {
    case: String,
    engine: &'static str,
    seed: u64,
    frame: Frame,
    scene: Scene,
}

/// Every repose frame: the stored LIGGGHTS/YADE references and the native frames of the
/// verify run in `native_root`, in (case, engine, seed) order.
fn load_all(native_root: &Path) -> Vec<Sample> {
    let mut out = Vec::new();
    for case in verify::default_cases().unwrap() {
        if !case.label.starts_with("repose") {
            continue;
        }
        for seed in 1..=5u64 {
            let d = native_root
                .join(&case.label)
                .join("native")
                .join(format!("seed-{seed}"));
            let s = verify::ensemble::seeded(&case.scene, seed);
            let res: serde_json::Value = serde_json::from_str(
                &std::fs::read_to_string(d.join("result.json"))
                    .unwrap_or_else(|e| panic!("{}: {e}", d.display())),
            )
            .unwrap();
            assert_eq!(
                res["key"]["scene_hash"].as_str().unwrap(),
                s.content_hash(),
                "{}: run of another scene",
                d.display()
            );
            out.push(Sample {
                case: case.label.clone(),
                engine: "native",
                seed,
                frame: Frame::read_csv(d.join("final.csv")).unwrap(),
                scene: s,
            });
        }
        for (engine, name) in [(Engine::Liggghts, "liggghts"), (Engine::Yade, "yade")] {
            let Some(reference::Stored::Frames { dir, provenance }) =
                reference::find(Path::new("reference"), &case.label, engine).unwrap()
            else {
                panic!("reference/{}/{name}: no stored frames", case.label)
            };
            assert_eq!(provenance.scene_hash, case.scene.content_hash(), "stale");
            for r in &provenance.runs {
                out.push(Sample {
                    case: case.label.clone(),
                    engine: name,
                    seed: r.seed,
                    frame: reference::read_frame(&dir, r).unwrap(),
                    scene: verify::ensemble::seeded(&case.scene, r.seed),
                });
            }
        }
    }
    out
}

// ---------------------------------------------------------------------------------------
// Candidate estimators
// ---------------------------------------------------------------------------------------

/// How a flank's surface points are made.
#[derive(Clone, Copy, Debug)]
enum Points {
    /// Top of the highest particle per bin of `bin` largest diameters (today's, at 1).
    Max { bin: f64 },
    /// Second highest particle top per bin of one diameter (a single perched particle
    /// does not set the surface).
    Second,
    /// Every particle of a bin whose top lies within `layer` diameters of the bin's
    /// highest one, as its own point (the whole top layer across the slot width).
    Layer { layer: f64 },
    /// One point per bin: the mean top of that layer.
    LayerMean { layer: f64 },
}

#[derive(Clone, Copy, Debug)]
enum Fit {
    /// Ordinary least squares.
    Lsq,
    /// Least squares with 2.5σ clipping, at most 3 rounds (today's).
    Clip,
    /// Theil–Sen: median of the pairwise slopes.
    TheilSen,
    /// Least absolute deviations (iteratively reweighted least squares).
    Lad,
}

#[derive(Clone, Copy, Debug)]
struct Estimator {
    points: Points,
    fit: Fit,
    /// Fitting window: fractions of the flank height above the toe (today's), or with
    /// `by_length` fractions of the flank's horizontal extent from the top.
    window: (f64, f64),
    by_length: bool,
}

impl Estimator {
    const TODAY: Estimator = Estimator {
        points: Points::Max { bin: 1.0 },
        fit: Fit::Clip,
        window: (0.15, 0.85),
        by_length: false,
    };

    fn name(&self) -> String {
        let p = match self.points {
            Points::Max { bin } => format!("max per {bin} d bin"),
            Points::Second => "2nd highest per d bin".into(),
            Points::Layer { layer } => format!("top layer ({layer} d), all particles"),
            Points::LayerMean { layer } => format!("top layer ({layer} d), bin mean"),
        };
        let f = match self.fit {
            Fit::Lsq => "LSQ",
            Fit::Clip => "clipped LSQ",
            Fit::TheilSen => "Theil–Sen",
            Fit::Lad => "LAD",
        };
        format!(
            "{p}, {f}, {:.0}–{:.0} % of the {}",
            100.0 * self.window.0,
            100.0 * self.window.1,
            if self.by_length { "length" } else { "height" }
        )
    }

    /// Angle of repose of one frame, degrees (`None`: too few points).
    fn angle(&self, s: &Sample) -> Option<f64> {
        let set = HeapSettings::from_scene(&s.scene).unwrap();
        let pts = surface_points(s, &set, self.points, self.window, self.by_length)?;
        let b = match self.fit {
            Fit::Lsq => linfit(&pts)?.1,
            Fit::Clip => clipped(pts)?,
            Fit::TheilSen => theil_sen(&pts)?,
            Fit::Lad => lad(&pts)?,
        };
        Some((-b).atan().to_degrees())
    }
}

/// The flank's bin surface (one diameter bins) with top and toe found as heap.rs does:
/// (top s, toe s, top height, toe height).
fn flank_extent(surf: &Surface, dmax: f64) -> Option<(f64, f64, f64, f64)> {
    let filled: Vec<(f64, f64)> = surf
        .s
        .iter()
        .zip(&surf.height)
        .filter_map(|(&s, h)| h.map(|h| (s, h)))
        .collect();
    if filled.len() < 3 {
        return None;
    }
    let (top, top_h) = filled.iter().copied().max_by(|a, b| a.1.total_cmp(&b.1))?;
    let toe = filled
        .iter()
        .filter(|p| p.0 > top)
        .find(|p| p.1 - surf.floor < dmax)
        .map(|p| p.0)
        .unwrap_or(filled[filled.len() - 1].0);
    Some((top, toe, top_h, surf.at(toe).unwrap_or(surf.floor)))
}

fn surface_points(
    s: &Sample,
    set: &HeapSettings,
    points: Points,
    (lo_f, hi_f): (f64, f64),
    by_length: bool,
) -> Option<Vec<(f64, f64)>> {
    let d = set.bin;
    let base = heap::free_surface(&s.frame, set, &set.axes)?;
    let (top, toe, top_h, toe_h) = flank_extent(&base, d)?;
    let dh = top_h - toe_h;
    let (lo, hi) = (toe_h + lo_f * dh, toe_h + hi_f * dh);
    let inside = |x: f64, h: f64| {
        if by_length {
            let t = (x - top) / (toe - top);
            t >= lo_f && t <= hi_f
        } else {
            x >= top && x <= toe && h >= lo && h <= hi
        }
    };
    if let Points::Max { bin } = points {
        let mut fine = set.clone();
        fine.bin = d * bin;
        let surf = heap::free_surface(&s.frame, &fine, &fine.axes)?;
        return Some(
            surf.s
                .iter()
                .zip(&surf.height)
                .filter_map(|(&x, h)| h.map(|h| (x, h)))
                .filter(|&(x, h)| inside(x, h))
                .collect(),
        );
    }
    let layer = match points {
        Points::Layer { layer } | Points::LayerMean { layer } => layer,
        _ => f64::INFINITY,
    };
    let n = base.height.len();
    let mut per_bin: Vec<Vec<(f64, f64)>> = vec![Vec::new(); n];
    for p in &s.frame.particles {
        let (ps, h, w) = set.axes.coords(p.position);
        let v2: f64 = p.velocity.iter().map(|x| x * x).sum();
        if w.abs() > 0.5 * set.width || ps < 0.0 || v2 > set.rest_speed * set.rest_speed {
            continue;
        }
        let k = ((ps / d).floor() as usize).min(n - 1);
        let Some(top_k) = base.height[k] else {
            continue;
        };
        if h + p.radius >= top_k - layer * d {
            per_bin[k].push((ps, h + p.radius));
        }
    }
    let mut out = Vec::new();
    for (k, v) in per_bin.iter_mut().enumerate() {
        let Some(top_k) = base.height[k] else {
            continue;
        };
        // The bin takes part when its surface (highest top) is in the window, for every
        // kind of points, so that all candidates fit the same stretch of flank.
        if !inside(base.s[k], top_k) {
            continue;
        }
        match points {
            Points::Layer { .. } => out.extend(v.iter().copied()),
            Points::LayerMean { .. } => {
                let m = v.iter().map(|p| p.1).sum::<f64>() / v.len() as f64;
                out.push((base.s[k], m));
            }
            Points::Second => {
                v.sort_by(|a, b| b.1.total_cmp(&a.1));
                out.push((base.s[k], v.get(1).unwrap_or(&v[0]).1));
            }
            Points::Max { .. } => unreachable!(),
        }
    }
    Some(out)
}

/// Least squares y = a + b x: (a, b, residual sd) — the analysis' own fit.
fn linfit(pts: &[(f64, f64)]) -> Option<(f64, f64, f64)> {
    heapseg::analysis::heap::linfit(pts).map(|(a, b, _, sd)| (a, b, sd))
}

/// The slope of the analysis' own clipped fit.
fn clipped(pts: Vec<(f64, f64)>) -> Option<f64> {
    heapseg::analysis::heap::clipped_linfit(pts).map(|((_, b, _, _), _)| b)
}

/// Least absolute deviations slope by iteratively reweighted least squares (weights
/// 1/max(|r|, 1e-3 of the point spread in y), 100 rounds from the least squares line).
fn lad(pts: &[(f64, f64)]) -> Option<f64> {
    let (mut a, mut b, _) = linfit(pts)?;
    let ys: Vec<f64> = pts.iter().map(|p| p.1).collect();
    let span =
        ys.iter().copied().fold(f64::MIN, f64::max) - ys.iter().copied().fold(f64::MAX, f64::min);
    let eps = 1e-3 * span.max(f64::MIN_POSITIVE);
    for _ in 0..100 {
        let w: Vec<f64> = pts
            .iter()
            .map(|p| 1.0 / (p.1 - a - b * p.0).abs().max(eps))
            .collect();
        let sw: f64 = w.iter().sum();
        let mx = pts.iter().zip(&w).map(|(p, w)| w * p.0).sum::<f64>() / sw;
        let my = pts.iter().zip(&w).map(|(p, w)| w * p.1).sum::<f64>() / sw;
        let sxx: f64 = pts
            .iter()
            .zip(&w)
            .map(|(p, w)| w * (p.0 - mx).powi(2))
            .sum();
        let sxy: f64 = pts
            .iter()
            .zip(&w)
            .map(|(p, w)| w * (p.0 - mx) * (p.1 - my))
            .sum();
        if sxx <= 0.0 {
            return None;
        }
        b = sxy / sxx;
        a = my - b * mx;
    }
    Some(b)
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn theil_sen(pts: &[(f64, f64)]) -> Option<f64> {
    let mut sl = Vec::new();
    for (i, p) in pts.iter().enumerate() {
        for q in &pts[i + 1..] {
            let dx = q.0 - p.0;
            if dx.abs() > 1e-12 {
                sl.push((q.1 - p.1) / dx);
            }
        }
    }
    (sl.len() >= 3).then(|| median(&mut sl))
}

fn mean_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let ss: f64 = v.iter().map(|x| (x - m).powi(2)).sum();
    (m, (ss / (n - 1.0)).sqrt())
}

/// Per (case, engine) group, in seed order: the values of `f` (None: a failed frame).
fn groups(
    all: &[Sample],
    f: &dyn Fn(&Sample) -> Option<f64>,
) -> Vec<(String, &'static str, Vec<Option<f64>>)> {
    let mut out: Vec<(String, &'static str, Vec<Option<f64>>)> = Vec::new();
    for s in all {
        let v = f(s);
        match out.last_mut() {
            Some(g) if g.0 == s.case && g.1 == s.engine => g.2.push(v),
            _ => out.push((s.case.clone(), s.engine, vec![v])),
        }
    }
    out
}

fn short(case: &str) -> String {
    case.replace("repose-slot-ci-mu", "μr ")
}

fn decide_text(c: &equivalence::Comparison) -> String {
    match (c.verdict, c.seeds_to_decide) {
        (Verdict::Inconclusive, Some(n)) => format!("{n}"),
        (Verdict::Inconclusive, None) => "> 1000".into(),
        (v, _) => v.as_str().into(),
    }
}

#[test]
#[ignore = "needs HEAPSEG_VERIFY_RUN (a verify run's native frames); prints docs/measured/angle-noise.md's tables"]
fn angle_noise_tables() {
    let root = PathBuf::from(std::env::var_os("HEAPSEG_VERIFY_RUN").expect(
        "set HEAPSEG_VERIFY_RUN to a `heapseg verify --seeds 5` output directory (see the module docs)",
    ));
    let all = load_all(&root);
    assert_eq!(all.len(), 45, "3 cases × 3 engines × 5 seeds");
    // Groups of 5 in seed order, native first: the pairing below matches seed k to seed k.
    for (i, s) in all.iter().enumerate() {
        assert_eq!(s.engine, ENGINES[(i / 5) % 3], "frame {i}");
        assert_eq!(
            s.seed,
            (i % 5) as u64 + 1,
            "frame {i}: {} {}",
            s.case,
            s.engine
        );
    }

    // 1. Today's estimator: spread of angle and packing, and the fit's own standard error.
    let today: Vec<_> = all
        .iter()
        .map(|s| heap::analyze(&s.frame, &s.scene).unwrap())
        .collect();
    println!("## Today's estimator, per case and engine (5 seeds)\n");
    println!(
        "| case | engine | angle mean | angle sd | rms fit stderr | packing mean | packing sd |"
    );
    println!("|---|---|---|---|---|---|---|");
    let (mut var_sum, mut se2_sum) = (0.0, 0.0);
    for chunk in all.iter().zip(&today).collect::<Vec<_>>().chunks(5) {
        let a: Vec<f64> = chunk.iter().map(|(_, m)| m.angle_of_repose_deg).collect();
        let p: Vec<f64> = chunk
            .iter()
            .map(|(_, m)| m.surface_packing_fraction)
            .collect();
        let se2 = chunk
            .iter()
            .map(|(_, m)| m.angle_stderr_deg.powi(2))
            .sum::<f64>()
            / 5.0;
        let (am, asd) = mean_sd(&a);
        let (pm, psd) = mean_sd(&p);
        var_sum += asd * asd;
        se2_sum += se2;
        let s = chunk[0].0;
        println!(
            "| {} | {} | {am:.2}° | {asd:.2}° | {:.2}° | {pm:.3} | {psd:.3} |",
            short(&s.case),
            s.engine,
            se2.sqrt()
        );
    }
    println!(
        "\npooled angle sd {:.2}°; rms regression stderr of one frame's fit {:.2}° ({:.0} % of the seed-to-seed variance)",
        (var_sum / 9.0).sqrt(),
        (se2_sum / 9.0).sqrt(),
        100.0 * se2_sum / var_sum
    );
    // Are the fit residuals independent (then the stderr is the estimator's noise)?
    let mut ac = Vec::new();
    for s in &all {
        let set = HeapSettings::from_scene(&s.scene).unwrap();
        let pts = surface_points(s, &set, Points::Max { bin: 1.0 }, (0.15, 0.85), false).unwrap();
        let (a, b, _) = linfit(&pts).unwrap();
        let r: Vec<f64> = pts.iter().map(|p| p.1 - a - b * p.0).collect();
        let c0: f64 = r.iter().map(|x| x * x).sum();
        let c1: f64 = r.windows(2).map(|w| w[0] * w[1]).sum();
        ac.push(c1 / c0);
    }
    println!(
        "lag-1 autocorrelation of the fit residuals (neighbouring bins), mean over the 45 frames: {:.2}\n",
        ac.iter().sum::<f64>() / ac.len() as f64
    );

    // 2. Candidates on the same frames.
    let mut cands = Vec::new();
    for points in [
        Points::Max { bin: 1.0 },
        Points::Max { bin: 0.5 },
        Points::Max { bin: 0.25 },
        Points::Second,
        Points::Layer { layer: 0.5 },
        Points::Layer { layer: 1.0 },
        Points::LayerMean { layer: 0.5 },
        Points::LayerMean { layer: 1.0 },
    ] {
        for fit in [Fit::Lsq, Fit::Clip, Fit::TheilSen, Fit::Lad] {
            for window in [(0.15, 0.85), (0.2, 0.8), (0.1, 0.9), (0.05, 0.95)] {
                cands.push(Estimator {
                    points,
                    fit,
                    window,
                    by_length: false,
                });
            }
        }
        if matches!(
            points,
            Points::Max { bin: 1.0 } | Points::Layer { layer: 1.0 }
        ) {
            for fit in [Fit::Clip, Fit::TheilSen] {
                for window in [(0.15, 0.85), (0.1, 0.9), (0.0, 0.9)] {
                    cands.push(Estimator {
                        points,
                        fit,
                        window,
                        by_length: true,
                    });
                }
            }
        }
    }
    let base = groups(&all, &|s| Estimator::TODAY.angle(s));
    let base_sd: Vec<f64> = base
        .iter()
        .map(|g| mean_sd(&g.2.iter().map(|x| x.unwrap()).collect::<Vec<_>>()).1)
        .collect();
    let base_mean: Vec<f64> = base
        .iter()
        .map(|g| mean_sd(&g.2.iter().map(|x| x.unwrap()).collect::<Vec<_>>()).0)
        .collect();
    println!("## Candidate estimators on the same 45 frames\n");
    println!(
        "pooled sd ratio = √(Σ var / Σ var today) over the 9 (case, engine) groups; groups ≤ 0.75: groups whose sd fell by ≥ 25 %; mean shift: largest |Δ mean| of a group against today's; native-relative shift: largest change of a (engine − native) difference\n"
    );
    println!(
        "| estimator | failed frames | pooled sd ratio | groups ≤ 0.75 | largest mean shift | largest shift of engine − native |"
    );
    println!("|---|---|---|---|---|---|");
    for e in &cands {
        let g = groups(&all, &|s| e.angle(s));
        let fails: usize = g
            .iter()
            .map(|g| g.2.iter().filter(|x| x.is_none()).count())
            .sum();
        if fails > 0 {
            println!("| {} | {fails} | — | — | — | — |", e.name());
            continue;
        }
        let stats: Vec<(f64, f64)> = g
            .iter()
            .map(|g| mean_sd(&g.2.iter().map(|x| x.unwrap()).collect::<Vec<_>>()))
            .collect();
        let v: f64 = stats.iter().map(|s| s.1 * s.1).sum();
        let bv: f64 = base_sd.iter().map(|s| s * s).sum();
        let better = stats
            .iter()
            .zip(&base_sd)
            .filter(|(s, b)| s.1 <= 0.75 * **b)
            .count();
        let shift = stats
            .iter()
            .zip(&base_mean)
            .map(|(s, b)| (s.0 - b).abs())
            .fold(0.0, f64::max);
        // groups are (case: native, liggghts, yade) triples
        let mut rel = 0.0f64;
        for c in 0..3 {
            for k in 1..3 {
                let new = stats[3 * c + k].0 - stats[3 * c].0;
                let old = base_mean[3 * c + k] - base_mean[3 * c];
                rel = rel.max((new - old).abs());
            }
        }
        println!(
            "| {} | 0 | {:.2} | {better}/9 | {shift:.2}° | {rel:.2}° |",
            e.name(),
            (v / bv).sqrt()
        );
    }

    // 3. Per group for today's and the best candidates: B in today's window, C and D
    //    (the lowest pooled ratios) with wider windows.
    let picks = [
        Estimator::TODAY,
        Estimator {
            points: Points::Layer { layer: 1.0 },
            fit: Fit::Clip,
            window: (0.15, 0.85),
            by_length: false,
        },
        Estimator {
            points: Points::Layer { layer: 1.0 },
            fit: Fit::TheilSen,
            window: (0.05, 0.95),
            by_length: false,
        },
        Estimator {
            points: Points::Layer { layer: 1.0 },
            fit: Fit::Clip,
            window: (0.0, 0.9),
            by_length: true,
        },
    ];
    println!(
        "\n## Per group: A = today's, B = {}, C = {}, D = {}\n",
        picks[1].name(),
        picks[2].name(),
        picks[3].name()
    );
    println!("| case | engine | mean A | sd A | mean B | sd B | mean C | sd C | mean D | sd D |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    let pg: Vec<_> = picks
        .iter()
        .map(|e| groups(&all, &|s| e.angle(s)))
        .collect();
    for i in 0..base.len() {
        let mut line = format!("| {} | {} |", short(&base[i].0), base[i].1);
        for g in &pg {
            let (m, s) = mean_sd(&g[i].2.iter().map(|x| x.unwrap()).collect::<Vec<_>>());
            line += &format!(" {m:.2}° | {s:.2}° |");
        }
        println!("{line}");
    }

    // 4. Pairing and seeds to decide.
    println!(
        "\n## Engine − native: Welch against paired (per seed), today's estimator; seeds per engine to decide at the {MARGIN}° margin (A Welch, A paired, B, C, D Welch)\n"
    );
    println!(
        "| case | engine | shares the feed schedule | Δ (A) | Welch 90 % half-width | paired 90 % half-width | r(engine, native) | seeds A Welch | seeds A paired | seeds B | seeds C | seeds D |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    for c in 0..3 {
        let vals = |g: &[(String, &'static str, Vec<Option<f64>>)], k: usize| -> Vec<f64> {
            g[3 * c + k].2.iter().map(|x| x.unwrap()).collect()
        };
        for k in 1..3 {
            let (a, n) = (vals(&pg[0], k), vals(&pg[0], 0));
            let w = equivalence::welch(&a, &n).unwrap();
            let p = equivalence::paired(&a, &n).unwrap();
            let (ma, sa) = mean_sd(&a);
            let (mn, sn) = mean_sd(&n);
            let r = a
                .iter()
                .zip(&n)
                .map(|(x, y)| (x - ma) * (y - mn))
                .sum::<f64>()
                / ((a.len() - 1) as f64 * sa * sn);
            let cw = equivalence::compare(&a, &n, MARGIN, false);
            let cp = equivalence::compare(&a, &n, MARGIN, true);
            let cb = equivalence::compare(&vals(&pg[1], k), &vals(&pg[1], 0), MARGIN, false);
            let cc = equivalence::compare(&vals(&pg[2], k), &vals(&pg[2], 0), MARGIN, false);
            let cd = equivalence::compare(&vals(&pg[3], k), &vals(&pg[3], 0), MARGIN, false);
            let engine = base[3 * c + k].1;
            println!(
                "| {} | {engine} | {} | {:.2}° | {:.2}° | {:.2}° | {r:.2} | {} | {} | {} | {} | {} |",
                short(&base[3 * c].0),
                if engine == "yade" {
                    "yes (feed.txt)"
                } else {
                    "no (own insert/rate/region)"
                },
                w.difference,
                w.half_width(0.90),
                p.half_width(0.90),
                decide_text(&cw),
                decide_text(&cp),
                decide_text(&cb),
                decide_text(&cc),
                decide_text(&cd),
            );
        }
    }
}
