//! The contact model: the Ip2/Law2 functors of the interaction loop (Hertz–Mindlin with
//! heapseg's dashpot, friction, the moment law) and the rolling fix-up runner.

use super::materials::PairTables;
use super::{Ctx, py};
use crate::scene::RollingModel;
use std::fmt::Write as _;

/// Sets `c.rolling` and warns for rolling models YADE cannot run (it runs `epsd` for
/// `cdt` and `cdt-relative`); refuses `cdt-explicit` and switched CDT ingredients
/// (`rolling_arm`, `rolling_load`, `rolling_omega`), which that substitution would drop
/// silently; writes no script text.
pub(super) fn check_rolling(c: &mut Ctx) -> crate::error::Result<()> {
    let rolling_pairs: Vec<_> = c
        .scene
        .pairs
        .iter()
        .filter(|p| p.effective_rolling() != RollingModel::None)
        .collect();
    for p in &rolling_pairs {
        let m = p.effective_rolling();
        let epsd_elastic = p.epsd_load() == Some(crate::scene::RollingLoad::Elastic);
        if m == RollingModel::CdtExplicit || p.cdt_switched() || epsd_elastic {
            return Err(crate::error::Error::Input(format!(
                "pairs {}/{}: rolling_model = \"{}\"{} has no YADE equivalent (YADE runs only the epsd-like moment of includeMoment); run this scene on the native engine",
                p.materials[0],
                p.materials[1],
                m.as_str(),
                if p.cdt_switched() {
                    " with switched rolling_arm/rolling_load/rolling_omega"
                } else if epsd_elastic {
                    " with rolling_load = \"elastic\" (YADE caps the moment with the total normal force)"
                } else {
                    ""
                }
            )));
        }
        if m == RollingModel::Cdt || m == RollingModel::CdtRelative {
            let w = format!(
                "pairs {}/{}: rolling_model = \"{}\" has no YADE equivalent (Law2_ScGeom_MindlinPhys_Mindlin offers only the elastic-plastic moment of includeMoment; Law2_ScGeom_ViscElPhys_Basic with mRtype = 1 does not normalise the angular velocity, so its torque grows with spin); this script runs \"epsd\" (k_r = k_t R*^2, cap mu_r R* |Fn|) instead",
                p.materials[0],
                p.materials[1],
                m.as_str()
            );
            if !c.warnings.contains(&w) {
                c.warnings.push(w);
            }
        }
    }
    c.rolling = !rolling_pairs.is_empty();
    Ok(())
}

/// A `MatchMaker` of (material i, material j, value) rows.
fn match_maker(rows: &[(usize, usize, f64)]) -> String {
    let inner: Vec<String> = rows
        .iter()
        .map(|(i, j, v)| format!("({i}, {j}, {})", py(*v)))
        .collect();
    format!("MatchMaker(matches=({},), algo='val')", inner.join(", "))
}

/// The Ip2 rolling defaults (krot, eta): exact for every sphere pair of a monodisperse
/// scene (equal spheres: eta = μr R*/R_mean = μr/2), then `Some`; else `None` (zeros).
fn rolling_defaults(c: &Ctx) -> Option<(f64, f64)> {
    let scene = c.scene;
    let [sp] = scene.species.as_slice() else {
        return None;
    };
    let (Some(m), Some(p)) = (
        scene.material(&sp.material),
        c.pairs.material(&sp.material, &sp.material),
    ) else {
        return None;
    };
    if p.rolling == RollingModel::None {
        return Some((0.0, 0.0));
    }
    let gmag = c.gmag();
    let r = sp.radius();
    let rs = 0.5 * r;
    let (es, gs) = (p.e_star, p.g_star);
    let mass = m.density * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    let kn = 4.0 / 3.0 * es * rs.sqrt();
    let d = if gmag > 0.0 {
        (mass * gmag / kn).powf(2.0 / 3.0)
    } else {
        1e-3 * rs
    };
    Some((8.0 * gs * (rs * d).sqrt() * rs * rs, 0.5 * p.mu_r))
}

/// Writes the contact-law section (`ip2 = Ip2_FrictMat_FrictMat_MindlinPhys(...)`,
/// `law = Law2_ScGeom_MindlinPhys_Mindlin(...)`); returns whether the rolling fix-up
/// needs to visit wall contacts only (one species: the Ip2 defaults fit sphere pairs).
pub(super) fn write_contact_law(c: &mut Ctx, pairs: &PairTables) -> bool {
    let _ = writeln!(
        c.s,
        "# contact law: Hertz-Mindlin with heapseg's dashpot (betan = betas = sqrt(5/6)|beta|), friction angle per pair"
    );
    let mut ip2_args = vec![format!("frictAngle={}", match_maker(&pairs.fric))];
    if !pairs.en.is_empty() {
        ip2_args.push(format!("en={}", match_maker(&pairs.en)));
        c.map(
            "pairs.restitution (effective, damping_via_en)",
            "Ip2 en=MatchMaker(e)",
        );
    } else if !pairs.betan.is_empty() {
        ip2_args.push(format!("betan={}", match_maker(&pairs.betan)));
        ip2_args.push(format!("betas={}", match_maker(&pairs.betan)));
        c.map(
            "pairs.restitution, restitution_mode",
            "Ip2 betan = betas = MatchMaker(sqrt(5/6)·|β(e, mode)|)",
        );
    }
    c.map("pairs.friction", "Ip2 frictAngle = MatchMaker(atan μ)");
    // rolling defaults (overridden per contact by the fix-up runner)
    let mut walls_only = false;
    if c.rolling {
        let defaults = rolling_defaults(c);
        walls_only = defaults.is_some();
        let (krot0, eta0) = defaults.unwrap_or((0.0, 0.0));
        ip2_args.push(format!("krot={}", py(krot0)));
        ip2_args.push("ktwist=0.0".into());
        ip2_args.push(format!("eta={}", py(eta0)));
    }
    let rolling = c.rolling;
    let w = &mut c.s;
    let _ = writeln!(
        w,
        "ip2 = Ip2_FrictMat_FrictMat_MindlinPhys({})",
        ip2_args.join(", ")
    );
    let _ = writeln!(
        w,
        "law = Law2_ScGeom_MindlinPhys_Mindlin(includeMoment={})",
        if rolling { "True" } else { "False" }
    );
    let _ = writeln!(w);
    c.map(
        "pairs.rolling_friction (epsd; cdt/cdt-relative run as epsd)",
        if rolling {
            "includeMoment=True + per-contact maxBendPl = μr R*, kr = k_t(δ_ref) R*² (fix-up PyRunner)"
        } else {
            "includeMoment=False (no pair has μr > 0)"
        },
    );
    walls_only
}

/// The rolling runner's loop over the interactions it has to visit, and its per-contact body.
const ROLL_BODY: &str = r#"        if not I.isReal or I.iterMadeReal <= last:
            continue
        a, b = I.id1, I.id2
        ma, mb = MAT[a], MAT[b]
        mu_r, es, gs = ROLL[(ma, mb) if ma <= mb else (mb, ma)]
        p = I.phys
        if mu_r == 0.0:
            # this step's law ran with the Ip2 defaults and already applied its moment
            # (-M on id1, +M on id2): take it back before Newton integrates, and drop it,
            # or (kr = 0 and maxBendPl = 0, which means no cap) it would act for the
            # whole contact
            m0 = p.momentBend
            O.forces.addT(a, m0); O.forces.addT(b, -m0)
            p.kr = 0.0; p.maxBendPl = 0.0; p.momentBend = yade.Vector3.Zero
            continue
        ra, rb = RAD[a], RAD[b]
        if KIND[a] == 'w':
            rs = rb; m = DENSITY[mb] * 4.0 / 3.0 * math.pi * rb ** 3
        elif KIND[b] == 'w':
            rs = ra; m = DENSITY[ma] * 4.0 / 3.0 * math.pi * ra ** 3
        else:
            rs = ra * rb / (ra + rb)
            m = min(DENSITY[ma] * ra ** 3, DENSITY[mb] * rb ** 3) * 4.0 / 3.0 * math.pi
        kn = 4.0 / 3.0 * es * math.sqrt(rs)
        d = (m * GMAG / kn) ** (2.0 / 3.0) if GMAG > 0.0 else 1e-3 * rs
        p.kr = 8.0 * gs * math.sqrt(rs * d) * rs * rs
        p.maxBendPl = mu_r * rs
    ROLL_LAST[0] = O.iter

"#;

/// Writes the rolling fix-up: the per-pair `ROLL` table and the `heapseg_roll()` runner.
pub(super) fn write_rolling_fixup(c: &mut Ctx, walls_only: bool) {
    let (scene, mats, gmag) = (c.scene, &c.mats, c.gmag());
    let w = &mut c.s;
    let _ = writeln!(
        w,
        "# rolling resistance per material pair: (mu_r, E* of heapseg, G* of heapseg), keyed by YADE material ids"
    );
    let _ = writeln!(w, "ROLL = {{");
    for i in 0..mats.len() {
        for j in i..mats.len() {
            if mats[i].geom.is_some() && mats[j].geom.is_some() {
                continue;
            }
            let (ma, mb) = (
                &scene.materials[mats[i].scene],
                &scene.materials[mats[j].scene],
            );
            let Some(p) = c.pairs.material(&ma.name, &mb.name) else {
                continue;
            };
            let mu_r = if p.rolling == RollingModel::None {
                0.0
            } else {
                p.mu_r
            };
            let _ = writeln!(
                w,
                "    ({i}, {j}): ({}, {}, {}),",
                py(mu_r),
                py(p.e_star),
                py(p.g_star)
            );
        }
    }
    let _ = writeln!(w, "}}");
    let densities: Vec<String> = mats.iter().map(|m| py(m.density)).collect();
    let _ = writeln!(w, "DENSITY = [{}]", densities.join(", "));
    let _ = writeln!(w, "GMAG = {}", py(gmag));
    let _ = writeln!(w, "ROLL_LAST = [-1]");
    let _ = writeln!(w);
    let _ = writeln!(w, "def heapseg_roll():");
    let _ = writeln!(
        w,
        "    # set cap and stiffness of every interaction made real since the last call"
    );
    let _ = writeln!(w, "    last = ROLL_LAST[0]");
    if walls_only {
        let _ = writeln!(
            w,
            "    # one species: sphere pairs have the Ip2 defaults already; visit wall contacts only"
        );
        let _ = writeln!(
            w,
            "    for I in [J for wid in WALLS for J in O.interactions.withBody(wid)]:"
        );
    } else {
        let _ = writeln!(w, "    for I in O.interactions:");
    }
    w.push_str(ROLL_BODY);
}
