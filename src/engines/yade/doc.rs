//! The generated `docs/yade-mapping.md`: the scene → YADE mapping (collected from the
//! scripts of every reference scene), the known model differences with what was verified
//! by probing YADE 2023.02a, and what each reference scene's script cannot express.

use super::script::{ScriptOptions, generate};
use crate::error::Result;
use crate::scene::{PRESETS, load_any};
use std::fmt::Write as _;

const DIFFERENCES: &str = r#"## Known differences and how the script handles them

Every statement below was checked against the installed Debian YADE 2023.02a: by
reading `Ip2_FrictMat_FrictMat_MindlinPhys::go` and `Law2_ScGeom_MindlinPhys_Mindlin::go`
of its sources, by printing the `MindlinPhys` of probe contacts (`phys.kno`, `phys.kso`,
`geom.refR1/refR2`), and by the live tests in `tests/yade_contact.rs`.

| Topic | YADE 2023.02a | heapseg / LIGGGHTS | What the script does |
|---|---|---|---|
| Effective moduli of unlike materials | E* = 1/((1−ν_a²)/E_a + (1−ν_b²)/E_b), G* = 1/((2−ν_a)/G_a + (2−ν_b)/G_b); k_s = 8 G* √(R* δ). Probed: a 1e7/0.25 – 2e7/0.35 pair gives `kso` = 270935.915…, exactly 8 G* √R*; the *arithmetic* average of G and ν (older YADE, and the issue's premise) would give 300091.04 — **2023.02a does not average arithmetically** | the same E*, G* | nothing to compensate; documented |
| Damping | c = 2 β_Y √(m* k) with k = 3/2 k_n √δ = S_n (S_t for shear); `betas` defaults to `betan`; `en`/`es` go through Thornton's fit (rebound = e) | EDEM: 2 √(5/6) β √(S m*), β = ln e/√(ln² e + π²) (e = 0.5 → rebound 0.550) | `betan = betas = √(5/6)·|β|` per material pair (`MatchMaker`), β from `beta_for(e, restitution_mode)`; measured: edem e = 0.5 → 0.54987 (EDEM law 0.55028), effective e = 0.5 → 0.49948, e = 0.8 → 0.79994; YADE `en` = 0.5 → 0.49950 |
| Shear damping | equal to the normal damping ratio, switched off while sliding | EDEM: same β in both directions | same ratio; the no-damping-while-sliding rule remains a difference |
| Normal force | total normal force clamped at 0 (no attraction) | clamped (`limitForce on`) | same |
| Radius at a wall | `utils.wall`: refR = R on both sides → R* = R/2; facet: refR = 2R → R* = 2R/3 | R* = R | each wall material gets a copy per geometry kind with E', ν' such that YADE's E*·√c and G*·√c equal heapseg's (c = 1/2, 2/3); for equal ν this is E_w = E/(√2 − 1) at a `utils.wall` (unit test); measured undamped peak overlap 4.625744e-5 m on a plane and on a facet rectangle vs Hertz with R* = R 4.625689e-5 m (R/2 would give 5.3135e-5 m). When the wall is much stiffer than the particles (Table 2 glass on steel) no positive modulus can raise k_n enough: a near-rigid wall is used and the script warns (k_n = 0.95 of heapseg's) |
| Rolling resistance | `includeMoment`: incremental bending moment with constant `krot`, capped at `maxBendPl·|Fn|`, `maxBendPl = eta·(R_a + R_b)/2` from the single Ip2 functor (so eta = μr/2 would be right for equal spheres, μr at a `utils.wall` only, wrong for unequal spheres and facets); eta = 0 leaves the spring uncapped | `epsd`: k_r = k_t R*², cap μr |F_n| R* with the total F_n (the elastic part k_n δ^{3/2} until 2026-12-18) | `includeMoment=True` only when some pair has μr > 0; a `PyRunner` after the interaction loop sets, on every interaction made real since its last call, `maxBendPl = μr R*` and `kr = 8 G* √(R* δ_ref) R*²` of its pair (μr = 0: `kr = 0`, `maxBendPl = 0` and `momentBend = 0`, and the moment the law applied in that first step with the Ip2 defaults is taken back with `O.forces.addT` before Newton integrates: with `maxBendPl = 0` YADE applies no cap and with `kr = 0` a stored moment never changes, so until 2026-12-21 the first step's moment, ~10⁻⁸ N·m, braked every sphere touching the mirror plane for the whole contact — in one-species scenes only: with two species the Ip2 defaults are `krot = 0`, `eta = 0`, so that first moment was zero, and the segregation case 1 references made before the fix came out bit-identical with today's script; the runner runs from iteration 0, `initRun=True`, since a PyRunner skips it by default); δ_ref = Hertz overlap under the lighter particle's weight (10⁻³ R* without gravity). With one species the Ip2 defaults (eta = μr/2, krot of that pair) are already exact for sphere pairs and the runner visits wall contacts only (`withBody`); otherwise it visits all interactions each step (in a 150-sphere heap the full visit doubled YADE's wall time). Measured: a sphere rolling on a plane with μr = 0.1 decelerates at 0.70095 m/s² vs (5/7) μr g = 0.70071; YADE's `MindlinPhys` of coarse–fine, fine–fine and coarse–coarse contacts hold exactly μr R* and k_r (a single eta = μr/2 would make the coarse–fine cap 33 % too large). Remaining differences: k_r fixed per contact (heapseg's grows with √δ; `rolling_stiffness = "reference"` runs YADE's fixed k_r on the native engine, and verify notes the difference otherwise), twisting moment off (`ktwist = 0`) |
| `cdt`, `cdt-relative` | no equivalent (`Law2_ScGeom_ViscElPhys_Basic` with `mRtype = 1` does not normalise ω: its "constant" torque grows with spin) | report Eq. 35 / LIGGGHTS `cdt` | run as `epsd` with a warning in the script and on stderr |
| Planar scenes | no planar mode | centres in y = plane_y | `state.blockedDOFs = 'yXZ'` on every sphere |
| Feed | `SpheresFactory` seeds from the clock, `maxParticles` 100 by default | seeded schedule | heapseg's `dem::feed::schedule` in `feed.txt`, inserted by a `PyRunner` at the first step at/after each time, advanced in free flight, shifted by the tank offset (native rule; "touched" = has a *real* interaction — `Body.intrs()` also lists potential pairs); a particle whose place is taken waits at the feed region and is tried again every step at its feed position and velocity, without holding up later ones, and is dropped 0.5 s after its time (native rule since 2026-12-21; before, it held up every later particle and was then placed along its free-fall path from its scheduled time, which after a stall lies inside the heap: a μr 0.5 repose run stalled 0.06 s, inserted the backlog into the heap and lost 48 of 908 particles). Not mirrored: the native engine also refuses a place that overlaps a wall |
| Output | `yade.export.text` writes `%g` (6 digits) | full precision | the script's own writer, `%.17g` |
| Service ports | a telnet prompt (from 9000) and an XMLRPC server (from 21000) bound to all interfaces at every start, even with `-n -x` | — | the runner's `sitecustomize.py` on `PYTHONPATH` rebinds them to 127.0.0.1 with a kernel-chosen port (logged as `heapseg-net:`) |
| Wall motion | non-dynamic bodies move with `state.vel` | translation | `state.vel` of the wall bodies |
| Threads | `-j N` = OpenMP threads | — | `--threads N` → `-j N`; on a loaded 2-core machine `-j 2` ran the 150-sphere heap 5× *slower* than `-j 1` (spin-waiting), so the tests use one thread |
| Removal | — | particles leaving the domain are removed | deleted after each output chunk |
"#;

/// The text of `docs/yade-mapping.md`.
pub fn mapping_doc() -> Result<String> {
    let mut rows: Vec<(String, String)> = Vec::new();
    let mut notes: Vec<(String, Vec<String>)> = Vec::new();
    for (name, _) in PRESETS {
        let scene = load_any(name, &[])?;
        let s = generate(&scene, &ScriptOptions::default())?;
        for m in s.mapping {
            if !rows.contains(&m) {
                rows.push(m);
            }
        }
        notes.push((name.to_string(), s.warnings));
    }
    let mut d = String::new();
    let _ = writeln!(d, "# heapseg scene → YADE 2023.02a mapping");
    let _ = writeln!(d);
    let _ = writeln!(
        d,
        "Generated by `src/engines/yade/doc.rs` (the golden test `tests/yade_scripts.rs` regenerates it); do not edit."
    );
    let _ = writeln!(
        d,
        "Scripts: `heapseg export yade SCENE --out DIR`; runs: `heapseg run SCENE --engine yade --out DIR [--threads N]`."
    );
    let _ = writeln!(d);
    let _ = writeln!(d, "## Scene keys → script");
    let _ = writeln!(d);
    let _ = writeln!(d, "| Scene key | Script |");
    let _ = writeln!(d, "|---|---|");
    for (k, v) in &rows {
        let _ = writeln!(
            d,
            "| {} | `{}` |",
            k.replace('|', "\\|"),
            v.replace('|', "\\|")
        );
    }
    let _ = writeln!(d);
    d.push_str(DIFFERENCES);
    let _ = writeln!(d);
    let _ = writeln!(d, "## What each reference scene's script cannot express");
    let _ = writeln!(d);
    for (name, ws) in notes {
        let _ = writeln!(d, "- **{name}**:");
        if ws.is_empty() {
            let _ = writeln!(d, "  nothing");
        }
        for w in ws {
            let _ = writeln!(d, "  - {w}");
        }
    }
    Ok(d)
}
