//! SLM parameters: the TOML file format, its validation, and the validated
//! [`SlmParams`] the solver takes.
//!
//! **Units.** The parameter file and everything inside the solver are SI: metres,
//! seconds, m/s, m³/s, angles in degrees (only the angle is not SI, because every table
//! of the report states it in degrees). The report's Tables 4–7 are in cm, cm/s and
//! cm³/s; [`super::presets`] converts them.
//!
//! ```toml
//! dimension = 2                 # 2 (planar, Eqs. 77–83) or 3 (conical, Eqs. 84–89)
//! mixing_ratio = 0.2            # M_i, fines fraction of the feed (solids volume)
//! feed_rate = 4.2e-5            # F_V, net (solids) volume feed rate, m³/s
//! layer_thickness = 5.0e-3      # h_t, total thickness of the flowing layer, m
//! heap_length = 0.30            # L, length of the heap line from the centre, m
//! width = 0.10                  # w, depth of the 2D apparatus, m (2D only)
//! feeder_opening = 0.05         # feeder opening (diameter), m (3D only)
//! repose_angle = 30.0           # φ, degrees
//! penetration_rate = 1.0e-3     # Q, m/s — or a [correlation] table (Eq. 76)
//! velocity_ratio = 0.2          # R = v_s / v_r
//! packing_rate = 0.0            # P, m/s
//! voidage_remained = 0.5        # ε_r
//! voidage_segregating = 0.5     # ε_rs
//! voidage_separated = 0.5       # ε_s
//! voidage_packed = 0.5          # ε_sp (optional, defaults to ε_s as in Eq. 83)
//!
//! [correlation]                 # Q from Eq. 76 instead of penetration_rate
//! a = 1.0e-4                    # A = α δ, m^(3-p)/s
//! b = 0.6                       # B = sqrt(2(1-β)/(3δ)), dimensionless
//! p = 2.0                       # exponent p
//! size_ratio = 0.2              # d_s / d_f
//! coarse_diameter = 3.0e-3      # d_f, m
//!
//! [numerics]                    # all optional
//! cells = 240                   # finite volumes along the heap line
//! rtol = 1e-5                   # BDF relative tolerance
//! atol = 1e-7                   # BDF absolute tolerance (state scaled: h/h_t, G/G_in)
//! end_time = 4.0                # s
//! output_times = [1.0, 2.0, 3.0, 4.0]   # s, ascending, each in (0, end_time]
//! exhaustion_thickness = 1e-3   # switch-off thickness of Q and P, fraction of h_t
//! scheme = "tvd"                # "upwind" (first order) or "tvd" (MUSCL, van Leer)
//! integrator = "ssp"            # "bdf" (diffsol, rtol/atol) or "ssp" (explicit SSP-RK3
//!                               # with split local sources, CFL-limited); default:
//!                               # bdf for upwind, ssp for tvd
//! cfl = 0.4                     # Courant number of the ssp integrator, in (0, 0.5]
//! ```

pub use super::penetration::Correlation;
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};

/// Planar (2D, between parallel walls) or conical (3D) heap.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Dimension {
    /// Eqs. 77–83, velocity Eq. 60, inlet velocity Eq. 72.
    Two,
    /// Eqs. 84–89, inlet velocity Eq. 88.
    Three,
}

impl Dimension {
    /// Parse `2` / `3`.
    pub fn from_number(n: i64) -> Option<Self> {
        match n {
            2 => Some(Dimension::Two),
            3 => Some(Dimension::Three),
            _ => None,
        }
    }
    /// `2` or `3`.
    pub fn number(self) -> u8 {
        match self {
            Dimension::Two => 2,
            Dimension::Three => 3,
        }
    }
}

/// The penetration rate: given, or from Eq. 76.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Penetration {
    Given(f64),
    Correlation(Correlation),
}

/// Spatial discretisation of the fluxes (see the module doc of [`super::model`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Scheme {
    /// First-order upwind: each face takes the value of the cell upstream.
    Upwind,
    /// Second-order MUSCL reconstruction with the van Leer limiter (TVD).
    Tvd,
}

impl Scheme {
    /// Valid names, as written in parameter files and on the command line.
    pub const NAMES: [&'static str; 2] = ["upwind", "tvd"];

    /// Parse `upwind` / `tvd`.
    pub fn from_name(s: &str) -> Option<Self> {
        match s {
            "upwind" => Some(Scheme::Upwind),
            "tvd" => Some(Scheme::Tvd),
            _ => None,
        }
    }

    /// `upwind` or `tvd`.
    pub fn name(self) -> &'static str {
        match self {
            Scheme::Upwind => "upwind",
            Scheme::Tvd => "tvd",
        }
    }
}

/// Time integration of the semi-discrete model (see [`super::explicit`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Integrator {
    /// diffsol's BDF on the DAE (variable order and step, `rtol`/`atol`).
    Bdf,
    /// Strang splitting: the local sources by L-stable, positivity-preserving
    /// second-order steps, the fluxes by the explicit SSP-RK3 of Shu and Osher at a
    /// Courant number `cfl`; the face flows from their constraint at every stage.
    Ssp,
}

impl Integrator {
    /// Valid names, as written in parameter files and on the command line.
    pub const NAMES: [&'static str; 2] = ["bdf", "ssp"];

    /// Parse `bdf` / `ssp`.
    pub fn from_name(s: &str) -> Option<Self> {
        match s {
            "bdf" => Some(Integrator::Bdf),
            "ssp" => Some(Integrator::Ssp),
            _ => None,
        }
    }

    /// `bdf` or `ssp`.
    pub fn name(self) -> &'static str {
        match self {
            Integrator::Bdf => "bdf",
            Integrator::Ssp => "ssp",
        }
    }

    /// The default integrator of a flux scheme: BDF for upwind, SSP for TVD (a TVD
    /// spatial scheme keeps fronts monotone only with a strong-stability-preserving
    /// time integrator; BDF of order ≥ 2 is not one, and undershoots ahead of the
    /// TVD fronts).
    pub fn for_scheme(scheme: Scheme) -> Self {
        match scheme {
            Scheme::Upwind => Integrator::Bdf,
            Scheme::Tvd => Integrator::Ssp,
        }
    }
}

/// Default Courant number of the SSP integrator.
pub const DEFAULT_CFL: f64 = 0.4;

/// Numerical settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Numerics {
    pub cells: usize,
    pub rtol: f64,
    pub atol: f64,
    pub end_time: f64,
    pub output_times: Vec<f64>,
    /// Thickness (fraction of h_t) at which the switching function of Q and P is
    /// 1/√2; see the module doc of [`super::model`].
    pub exhaustion_thickness: f64,
    /// Flux discretisation.
    pub scheme: Scheme,
    /// Time integration (`None`: [`Integrator::for_scheme`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub integrator: Option<Integrator>,
    /// Courant number of the SSP integrator, in (0, ½] (½ is the limit under which
    /// its steps keep thicknesses ≥ 0 and fronts monotone).
    #[serde(default = "default_cfl")]
    pub cfl: f64,
}

fn default_cfl() -> f64 {
    DEFAULT_CFL
}

impl Numerics {
    /// The integrator that runs: the set one, else the scheme's default.
    pub fn integrator(&self) -> Integrator {
        self.integrator
            .unwrap_or_else(|| Integrator::for_scheme(self.scheme))
    }
}

/// Default flux discretisation (chosen by `heapseg slm bench`; see the README).
pub const DEFAULT_SCHEME: Scheme = Scheme::Upwind;

impl Default for Numerics {
    fn default() -> Self {
        Self {
            cells: 240,
            rtol: 1e-5,
            atol: 1e-7,
            end_time: 4.0,
            output_times: vec![1.0, 2.0, 3.0, 4.0],
            exhaustion_thickness: 1e-3,
            scheme: DEFAULT_SCHEME,
            integrator: None,
            cfl: DEFAULT_CFL,
        }
    }
}

/// Smallest mixing ratio M_i the solver starts from (at 1e-9 the BDF fails at t = 0
/// with "step size is too small"; 1e-8 solves Table 7 in 2D and 3D).
pub const MIN_MIXING_RATIO: f64 = 1e-8;
/// Loosest absolute tolerance accepted in a parameter file (1e-5 and 1e-4 stall
/// Table 7 in 3D, 1e-2 gives negative thicknesses; 1e-6 and tighter solve).
pub const MAX_ATOL: f64 = 1e-6;
/// Sharpest exhaustion switch accepted (1e-5 and below stall the solver on Table 7).
pub const MIN_EXHAUSTION_THICKNESS: f64 = 1e-4;

/// Validated SLM parameters, SI units.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SlmParams {
    pub dimension: Dimension,
    /// M_i.
    pub mixing_ratio: f64,
    /// F_V, m³/s (net solids volume).
    pub feed_rate: f64,
    /// h_t, m.
    pub layer_thickness: f64,
    /// L, m.
    pub heap_length: f64,
    /// w, m (2D).
    pub width: f64,
    /// Feeder opening diameter, m (3D).
    pub feeder_opening: f64,
    /// φ, degrees.
    pub repose_angle: f64,
    pub penetration: Penetration,
    /// R.
    pub velocity_ratio: f64,
    /// P, m/s.
    pub packing_rate: f64,
    pub voidage_remained: f64,
    pub voidage_segregating: f64,
    pub voidage_separated: f64,
    pub voidage_packed: f64,
    pub numerics: Numerics,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CorrelationFile {
    a: f64,
    b: f64,
    p: f64,
    size_ratio: f64,
    coarse_diameter: f64,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct NumericsFile {
    cells: Option<i64>,
    rtol: Option<f64>,
    atol: Option<f64>,
    end_time: Option<f64>,
    output_times: Option<Vec<f64>>,
    exhaustion_thickness: Option<f64>,
    scheme: Option<String>,
    integrator: Option<String>,
    cfl: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ParamsFile {
    dimension: i64,
    mixing_ratio: f64,
    feed_rate: f64,
    layer_thickness: f64,
    heap_length: f64,
    width: Option<f64>,
    feeder_opening: Option<f64>,
    repose_angle: f64,
    penetration_rate: Option<f64>,
    correlation: Option<CorrelationFile>,
    velocity_ratio: f64,
    packing_rate: f64,
    voidage_remained: f64,
    voidage_segregating: f64,
    voidage_separated: f64,
    voidage_packed: Option<f64>,
    #[serde(default)]
    numerics: NumericsFile,
}

fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())]
        .bytes()
        .filter(|&b| b == b'\n')
        .count()
        + 1
}

impl SlmParams {
    /// Parse and validate a parameter file's text; `file` names it in errors.
    ///
    /// TOML syntax errors, wrong types and unknown keys give [`Error::Parse`] with the
    /// line; values out of range give [`Error::Invalid`] listing every problem.
    pub fn from_toml_str(text: &str, file: &str) -> Result<Self> {
        let raw: ParamsFile = toml::from_str(text).map_err(|e| Error::Parse {
            file: file.to_string(),
            line: e.span().map(|s| line_of(text, s.start)).unwrap_or(0),
            message: e.message().trim().to_string(),
        })?;
        let mut problems = Vec::new();
        let dimension = match Dimension::from_number(raw.dimension) {
            Some(d) => d,
            None => {
                problems.push(format!("dimension = {}: must be 2 or 3", raw.dimension));
                Dimension::Two
            }
        };
        let penetration = match (raw.penetration_rate, raw.correlation) {
            (Some(q), None) => Penetration::Given(q),
            (None, Some(c)) => Penetration::Correlation(Correlation {
                a: c.a,
                b: c.b,
                p: c.p,
                size_ratio: c.size_ratio,
                coarse_diameter: c.coarse_diameter,
            }),
            (Some(_), Some(_)) => {
                problems.push(
                    "penetration_rate and [correlation] both given: give exactly one (Q directly, or A, B, p for Eq. 76)"
                        .to_string(),
                );
                Penetration::Given(0.0)
            }
            (None, None) => {
                problems.push(
                    "penetration_rate missing: give penetration_rate (m/s) or a [correlation] table (Eq. 76)"
                        .to_string(),
                );
                Penetration::Given(0.0)
            }
        };
        let width = match (dimension, raw.width) {
            (_, Some(w)) => w,
            (Dimension::Two, None) => {
                problems.push("width missing: required for dimension = 2 (m)".to_string());
                f64::NAN
            }
            (Dimension::Three, None) => 0.0,
        };
        let feeder_opening = match (dimension, raw.feeder_opening) {
            (_, Some(d)) => d,
            (Dimension::Three, None) => {
                problems.push("feeder_opening missing: required for dimension = 3 (m)".to_string());
                f64::NAN
            }
            (Dimension::Two, None) => 0.0,
        };
        let d = Numerics::default();
        let n = raw.numerics;
        let cells = match n.cells {
            None => d.cells,
            Some(c) if (10..=100_000).contains(&c) => c as usize,
            Some(c) => {
                problems.push(format!(
                    "numerics.cells = {c}: must be an integer in [10, 100000]"
                ));
                d.cells
            }
        };
        let scheme = match n.scheme.as_deref() {
            None => d.scheme,
            Some(name) => Scheme::from_name(name).unwrap_or_else(|| {
                problems.push(format!(
                    "numerics.scheme = \"{name}\": must be one of {}",
                    Scheme::NAMES.map(|n| format!("\"{n}\"")).join(", ")
                ));
                d.scheme
            }),
        };
        let integrator = n.integrator.as_deref().and_then(|name| {
            let i = Integrator::from_name(name);
            if i.is_none() {
                problems.push(format!(
                    "numerics.integrator = \"{name}\": must be one of {}",
                    Integrator::NAMES.map(|n| format!("\"{n}\"")).join(", ")
                ));
            }
            i
        });
        let cfl = match n.cfl {
            None => d.cfl,
            Some(c) if c > 0.0 && c <= 0.5 => c,
            Some(c) => {
                problems.push(format!(
                    "numerics.cfl = {c}: must be in (0, 0.5] (0.5 is the positivity limit of the van Leer face values)"
                ));
                d.cfl
            }
        };
        let end_time = n.end_time.unwrap_or(d.end_time);
        let output_times = n
            .output_times
            .unwrap_or_else(|| vec![end_time / 4.0, end_time / 2.0, 0.75 * end_time, end_time]);
        let numerics = Numerics {
            cells,
            rtol: n.rtol.unwrap_or(d.rtol),
            atol: n.atol.unwrap_or(d.atol),
            end_time,
            output_times,
            exhaustion_thickness: n.exhaustion_thickness.unwrap_or(d.exhaustion_thickness),
            scheme,
            integrator,
            cfl,
        };
        let params = SlmParams {
            dimension,
            mixing_ratio: raw.mixing_ratio,
            feed_rate: raw.feed_rate,
            layer_thickness: raw.layer_thickness,
            heap_length: raw.heap_length,
            width,
            feeder_opening,
            repose_angle: raw.repose_angle,
            penetration,
            velocity_ratio: raw.velocity_ratio,
            packing_rate: raw.packing_rate,
            voidage_remained: raw.voidage_remained,
            voidage_segregating: raw.voidage_segregating,
            voidage_separated: raw.voidage_separated,
            voidage_packed: raw.voidage_packed.unwrap_or(raw.voidage_separated),
            numerics,
        };
        // a missing width or opening is already reported above: not again as NaN
        let width_missing = raw.width.is_none();
        let opening_missing = raw.feeder_opening.is_none();
        problems.extend(params.problems().into_iter().filter(|m| {
            !(width_missing && m.starts_with("width = ")
                || opening_missing && m.starts_with("feeder_opening = "))
        }));
        if problems.is_empty() {
            Ok(params)
        } else {
            problems.dedup();
            Err(Error::Invalid {
                file: file.to_string(),
                problems,
            })
        }
    }

    /// Read and validate a parameter file.
    pub fn from_file(path: &std::path::Path) -> Result<Self> {
        let text = crate::error::read_text(path)?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// Validate parameters built in code (presets, studies); `name` labels errors.
    pub fn validated(self, name: &str) -> Result<Self> {
        let problems = self.problems();
        if problems.is_empty() {
            Ok(self)
        } else {
            Err(Error::Invalid {
                file: name.to_string(),
                problems,
            })
        }
    }

    /// Inner end of the heap line x_0: 0 in 2D; in 3D the slant distance at which the
    /// cone's horizontal radius equals the feeder opening's radius, x_0 = D/(2 cos φ)
    /// (the feed lands on the apex disc of the opening's diameter; Eq. 88 is written
    /// with the slant distance x and circumference 2π x cos φ).
    pub fn inner_radius(&self) -> f64 {
        match self.dimension {
            Dimension::Two => 0.0,
            Dimension::Three => self.feeder_opening / (2.0 * self.cos_phi()),
        }
    }

    /// cos φ.
    pub fn cos_phi(&self) -> f64 {
        self.repose_angle.to_radians().cos()
    }

    /// Penetration rate Q in m/s: the given value, or Eq. 76 with K = F_V/(1 − ε)
    /// (Eq. 74) and ε the voidage of the fed (segregating) mixture, ε_rs.
    pub fn penetration_rate(&self) -> f64 {
        match self.penetration {
            Penetration::Given(q) => q,
            Penetration::Correlation(c) => super::penetration::q_eq76(
                &c,
                self.mixing_ratio,
                self.feed_rate,
                self.feed_rate / (1.0 - self.voidage_segregating),
            ),
        }
    }

    /// Inlet velocity of the segregating sub-layer v_rs,i (Eq. 81): from Eq. 72 in 2D,
    /// F_V = v h_t w (1 − ε_rs); from Eq. 88 in 3D at x = x_0.
    pub fn inlet_velocity(&self) -> f64 {
        let bulk = self.feed_rate / (1.0 - self.voidage_segregating);
        match self.dimension {
            Dimension::Two => bulk / (self.layer_thickness * self.width),
            Dimension::Three => {
                bulk / (2.0
                    * std::f64::consts::PI
                    * self.inner_radius()
                    * self.cos_phi()
                    * self.layer_thickness)
            }
        }
    }

    /// Every range problem, each naming key, value and what is valid.
    pub fn problems(&self) -> Vec<String> {
        let mut p = Vec::new();
        let mut check = |ok: bool, msg: String| {
            if !ok {
                p.push(msg);
            }
        };
        let m = self.mixing_ratio;
        check(
            (MIN_MIXING_RATIO..1.0).contains(&m),
            format!(
                "mixing_ratio = {m}: must be in [{MIN_MIXING_RATIO:e}, 1) (below it the stiff solver cannot start; tests/robust_inputs.rs)"
            ),
        );
        let f = self.feed_rate;
        check(
            f > 0.0 && f.is_finite(),
            format!("feed_rate = {f}: must be > 0 (m³/s, net volume)"),
        );
        let h = self.layer_thickness;
        check(
            h > 0.0 && h.is_finite(),
            format!("layer_thickness = {h}: must be > 0 (m)"),
        );
        let l = self.heap_length;
        check(
            l > 0.0 && l.is_finite(),
            format!("heap_length = {l}: must be > 0 (m)"),
        );
        if l > 0.0 && h > 0.0 {
            check(
                h < l,
                format!("layer_thickness = {h}: must be smaller than heap_length = {l}"),
            );
        }
        match self.dimension {
            Dimension::Two => {
                let w = self.width;
                check(
                    w > 0.0 && w.is_finite(),
                    format!("width = {w}: must be > 0 (m)"),
                );
            }
            Dimension::Three => {
                let d = self.feeder_opening;
                check(
                    d > 0.0 && d.is_finite(),
                    format!("feeder_opening = {d}: must be > 0 (m)"),
                );
                let x0 = self.inner_radius();
                if d > 0.0 && l > 0.0 && self.repose_angle > 0.0 && self.repose_angle < 90.0 {
                    check(
                        x0 < 0.9 * l,
                        format!(
                            "feeder_opening = {d}: its radius along the heap line ({x0:.4} m) must be below 0.9 × heap_length = {:.4} m",
                            0.9 * l
                        ),
                    );
                }
            }
        }
        let a = self.repose_angle;
        check(
            a > 0.0 && a < 90.0,
            format!("repose_angle = {a}: must be in (0, 90) degrees"),
        );
        match self.penetration {
            Penetration::Given(q) => check(
                q >= 0.0 && q.is_finite(),
                format!("penetration_rate = {q}: must be >= 0 (m/s)"),
            ),
            Penetration::Correlation(c) => {
                check(
                    c.a >= 0.0 && c.a.is_finite(),
                    format!("correlation.a = {}: must be >= 0", c.a),
                );
                check(
                    c.b > 0.0 && c.b.is_finite(),
                    format!("correlation.b = {}: must be > 0", c.b),
                );
                check(
                    c.p > 0.0 && c.p <= 10.0,
                    format!("correlation.p = {}: must be in (0, 10]", c.p),
                );
                check(
                    c.size_ratio > 0.0 && c.size_ratio < 1.0,
                    format!(
                        "correlation.size_ratio = {}: must be in (0, 1) (d_s/d_f, fines are smaller)",
                        c.size_ratio
                    ),
                );
                check(
                    c.coarse_diameter > 0.0 && c.coarse_diameter.is_finite(),
                    format!(
                        "correlation.coarse_diameter = {}: must be > 0 (m)",
                        c.coarse_diameter
                    ),
                );
            }
        }
        let r = self.velocity_ratio;
        check(
            r > 0.0 && r <= 1.0,
            format!(
                "velocity_ratio = {r}: must be in (0, 1] (the separated sub-layer is not faster than the remained one)"
            ),
        );
        let pk = self.packing_rate;
        check(
            pk >= 0.0 && pk.is_finite(),
            format!("packing_rate = {pk}: must be >= 0 (m/s)"),
        );
        for (key, v) in [
            ("voidage_remained", self.voidage_remained),
            ("voidage_segregating", self.voidage_segregating),
            ("voidage_separated", self.voidage_separated),
            ("voidage_packed", self.voidage_packed),
        ] {
            check(
                (0.0..1.0).contains(&v),
                format!("{key} = {v}: must be in [0, 1)"),
            );
        }
        let n = &self.numerics;
        check(
            n.cells >= 10 && n.cells <= 100_000,
            format!("numerics.cells = {}: must be in [10, 100000]", n.cells),
        );
        check(
            n.rtol > 0.0 && n.rtol <= 0.1,
            format!("numerics.rtol = {}: must be in (0, 0.1]", n.rtol),
        );
        check(
            n.atol > 0.0 && n.atol <= MAX_ATOL,
            format!(
                "numerics.atol = {}: must be in (0, {MAX_ATOL:e}] (looser tolerances give negative thicknesses or stall the solver)",
                n.atol
            ),
        );
        check(
            n.end_time > 0.0 && n.end_time <= 1e6,
            format!("numerics.end_time = {}: must be in (0, 1e6] s", n.end_time),
        );
        check(
            !n.output_times.is_empty() && n.output_times.len() <= 1000,
            format!(
                "numerics.output_times has {} entries: give 1 to 1000 times",
                n.output_times.len()
            ),
        );
        for (i, &t) in n.output_times.iter().enumerate() {
            check(
                t > 0.0 && t <= n.end_time,
                format!(
                    "numerics.output_times[{i}] = {t}: must be in (0, end_time = {}]",
                    n.end_time
                ),
            );
            if i > 0 {
                check(
                    t > n.output_times[i - 1],
                    format!("numerics.output_times[{i}] = {t}: times must be strictly ascending"),
                );
            }
        }
        let e = n.exhaustion_thickness;
        check(
            (MIN_EXHAUSTION_THICKNESS..=0.05).contains(&e),
            format!(
                "numerics.exhaustion_thickness = {e}: must be in [{MIN_EXHAUSTION_THICKNESS:e}, 0.05] (fraction of h_t; a sharper switch stalls the solver)"
            ),
        );
        // Values each in range can still combine into no usable velocity (a product
        // that underflows or overflows).
        if p.is_empty() {
            let v = self.inlet_velocity();
            if !(v.is_finite() && v > 0.0) {
                let geometry = match self.dimension {
                    Dimension::Two => format!("width = {}", self.width),
                    Dimension::Three => format!("feeder_opening = {}", self.feeder_opening),
                };
                p.push(format!(
                    "feed_rate = {}, layer_thickness = {}, {geometry}: the inlet velocity of the segregating sub-layer (Eq. 81) would be {v} m/s; these values must give a finite positive velocity",
                    self.feed_rate, self.layer_thickness
                ));
            }
            let q = self.penetration_rate();
            if !(q.is_finite() && q >= 0.0) {
                p.push(format!(
                    "the penetration rate Q from the correlation (Eq. 76) would be {q} m/s; it must be finite and ≥ 0 (check correlation.a, b, p and coarse_diameter)"
                ));
            }
        }
        p
    }
}
