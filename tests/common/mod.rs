//! Shared scene fixtures of the tests: [`SceneToml`], a builder of scene files (the
//! materials, pairs, species and the open glass box most tests pour into), and the
//! contact-test helpers of the DEM tests ([`scene`], [`particle`], [`plane`]).
//!
//! The builder writes TOML and loads it through the same [`load_str`] as any user scene,
//! so a fixture is validated exactly like a file on disk, and [`SceneToml::toml`] shows the
//! text a failing test ran.
#![allow(dead_code)]

use heapseg::scene::{Scene, load_str};
use std::fmt::Write as _;

/// A scene file under construction (see the module docs).
#[derive(Debug, Clone)]
pub struct SceneToml {
    text: String,
}

fn v3(v: [f64; 3]) -> String {
    format!("[{:?}, {:?}, {:?}]", v[0], v[1], v[2])
}

impl SceneToml {
    /// `name`, `dimension` and the domain box.
    pub fn new(name: &str, dimension: u8, min: [f64; 3], max: [f64; 3]) -> Self {
        Self {
            text: format!(
                "name = \"{name}\"\ndimension = {dimension}\n[domain]\nmin = {}\nmax = {}\n",
                v3(min),
                v3(max)
            ),
        }
    }

    /// Gravity (the scene default is [0, 0, -9.81]). Must come before any table.
    pub fn gravity(mut self, g: [f64; 3]) -> Self {
        let at = self
            .text
            .find("[domain]")
            .expect("gravity before the tables");
        self.text.insert_str(at, &format!("gravity = {}\n", v3(g)));
        self
    }

    /// The plane of a planar scene, y = `y` (default: the middle of the domain's y
    /// range). Must come before any table.
    pub fn plane_y(mut self, y: f64) -> Self {
        let at = self
            .text
            .find("[domain]")
            .expect("plane_y before the tables");
        self.text.insert_str(at, &format!("plane_y = {y:?}\n"));
        self
    }

    /// A material.
    pub fn material(mut self, name: &str, density: f64, youngs: f64, poisson: f64) -> Self {
        let _ = write!(
            self.text,
            "[[materials]]\nname = \"{name}\"\ndensity = {density:?}\nyoungs_modulus = {youngs:e}\npoisson_ratio = {poisson:?}\n"
        );
        self
    }

    /// The tests' glass: ρ = 2500 kg/m³, ν = 0.25, softened to E = `youngs`.
    pub fn glass(self, youngs: f64) -> Self {
        self.material("glass", 2500.0, youngs, 0.25)
    }

    /// A material pair with restitution and friction; `extra` holds further `key = value`
    /// lines (rolling friction, restitution mode), may be empty.
    pub fn pair(mut self, a: &str, b: &str, restitution: f64, friction: f64, extra: &str) -> Self {
        let _ = write!(
            self.text,
            "[[pairs]]\nmaterials = [\"{a}\", \"{b}\"]\nrestitution = {restitution:?}\nfriction = {friction:?}\n"
        );
        if !extra.is_empty() {
            self.text.push_str(extra.trim_end());
            self.text.push('\n');
        }
        self
    }

    /// A species of diameter `d` (m).
    pub fn species(mut self, name: &str, d: f64, material: &str) -> Self {
        let _ = write!(
            self.text,
            "[[species]]\nname = \"{name}\"\ndiameter = {d:?}\nmaterial = \"{material}\"\n"
        );
        self
    }

    /// A plane wall through `point` with inward `normal`; `name` may be empty.
    pub fn plane(mut self, name: &str, point: [f64; 3], normal: [f64; 3], material: &str) -> Self {
        self.text.push_str("[[walls]]\nkind = \"plane\"\n");
        if !name.is_empty() {
            let _ = writeln!(self.text, "name = \"{name}\"");
        }
        let _ = write!(
            self.text,
            "point = {}\nnormal = {}\nmaterial = \"{material}\"\n",
            v3(point),
            v3(normal)
        );
        self
    }

    /// The open box of `material` that the pour tests fill: the floor z = min.z and the
    /// four side planes x = min.x, x = max.x, y = min.y, y = max.y (in that order; the
    /// order is the walls' index in the scene).
    pub fn open_box(self, min: [f64; 3], max: [f64; 3], material: &str) -> Self {
        self.plane("", min, [0.0, 0.0, 1.0], material)
            .plane("", min, [1.0, 0.0, 0.0], material)
            .plane("", [max[0], min[1], min[2]], [-1.0, 0.0, 0.0], material)
            .plane("", min, [0.0, 1.0, 0.0], material)
            .plane("", [min[0], max[1], min[2]], [0.0, -1.0, 0.0], material)
    }

    /// Any further TOML (`[feed]`, `[run]`, `[analysis]`, `[[particles]]` tables).
    pub fn raw(mut self, toml: &str) -> Self {
        self.text.push_str(toml.trim_start_matches('\n'));
        if !self.text.ends_with('\n') {
            self.text.push('\n');
        }
        self
    }

    /// The scene file's text.
    pub fn toml(&self) -> &str {
        &self.text
    }

    /// Load and validate the scene (panics with the text on an invalid fixture).
    pub fn load(&self) -> Scene {
        load_str(&self.text, "test fixture", &[]).unwrap_or_else(|e| panic!("{e}\n{}", self.text))
    }
}

/// A glass-like material softened to E = `youngs` Pa (ν = 0.25, ρ = 2500).
pub struct Mat {
    pub youngs: f64,
    pub poisson: f64,
    pub density: f64,
}

pub const SOFT: Mat = Mat {
    youngs: 1e7,
    poisson: 0.25,
    density: 2500.0,
};

/// Contact properties of the single pair.
#[derive(Clone)]
pub struct PairSpec {
    pub e: f64,
    pub mode: &'static str,
    pub mu: f64,
    pub mu_r: f64,
    pub model: &'static str,
}

impl PairSpec {
    pub fn restitution(e: f64) -> Self {
        Self {
            e,
            mode: "edem",
            mu: 0.0,
            mu_r: 0.0,
            model: "none",
        }
    }
}

/// A scene with one material ("m", also used by the walls), the given species
/// (name, diameter), walls (TOML snippets), particles (TOML snippets), gravity, time step
/// and duration.
#[allow(clippy::too_many_arguments)]
pub fn scene(
    dim: u8,
    mat: &Mat,
    pair: &PairSpec,
    species: &[(&str, f64)],
    walls: &[String],
    particles: &[String],
    gravity: [f64; 3],
    dt: f64,
    duration: f64,
    extra: &str,
) -> Scene {
    let mut s = format!(
        "name = \"t\"\ndimension = {dim}\ngravity = [{}, {}, {}]\n[domain]\nmin = [-1.0, -1.0, -1.0]\nmax = [1.0, 1.0, 1.0]\n\
         [[materials]]\nname = \"m\"\ndensity = {}\nyoungs_modulus = {:e}\npoisson_ratio = {}\n\
         [[pairs]]\nmaterials = [\"m\", \"m\"]\nrestitution = {}\nrestitution_mode = \"{}\"\nfriction = {}\nrolling_friction = {}\nrolling_model = \"{}\"\n",
        gravity[0],
        gravity[1],
        gravity[2],
        mat.density,
        mat.youngs,
        mat.poisson,
        pair.e,
        pair.mode,
        pair.mu,
        pair.mu_r,
        pair.model
    );
    for (n, d) in species {
        s += &format!("[[species]]\nname = \"{n}\"\ndiameter = {d:e}\nmaterial = \"m\"\n");
    }
    for w in walls {
        s += "[[walls]]\n";
        s += w;
        s += "\nmaterial = \"m\"\n";
    }
    for p in particles {
        s += "[[particles]]\n";
        s += p;
        s += "\n";
    }
    s += &format!("[run]\ntime_step = {dt:e}\nduration = {duration:e}\n{extra}\n");
    load_str(&s, "test scene", &[]).unwrap_or_else(|e| panic!("{e}\n{s}"))
}

pub fn particle(species: &str, pos: [f64; 3], vel: [f64; 3], omega: [f64; 3]) -> String {
    format!(
        "species = \"{species}\"\nposition = [{:e}, {:e}, {:e}]\nvelocity = [{:e}, {:e}, {:e}]\nomega = [{:e}, {:e}, {:e}]",
        pos[0], pos[1], pos[2], vel[0], vel[1], vel[2], omega[0], omega[1], omega[2]
    )
}

pub fn plane(point: [f64; 3], normal: [f64; 3]) -> String {
    format!(
        "kind = \"plane\"\npoint = [{:e}, {:e}, {:e}]\nnormal = [{:e}, {:e}, {:e}]",
        point[0], point[1], point[2], normal[0], normal[1], normal[2]
    )
}

/// E* of two equal materials, R* and m* of two equal spheres / a sphere and a wall.
pub fn e_star(m: &Mat) -> f64 {
    m.youngs / (2.0 * (1.0 - m.poisson * m.poisson))
}
pub fn e_star_wall(m: &Mat) -> f64 {
    e_star(m)
}
pub fn mass(m: &Mat, d: f64) -> f64 {
    m.density * std::f64::consts::PI * d * d * d / 6.0
}

/// A small heap (150 spheres of 2 mm) against a mirror (symmetry) plane in a
/// one-particle-deep steel slot: the YADE heap test's scene, and the smallest heap the
/// analysis can measure an angle on.
pub fn mini_heap() -> Scene {
    mini_heap_toml().load()
}

/// The TOML of [`mini_heap`] (to write it as a scene file).
pub fn mini_heap_toml() -> SceneToml {
    let (o, x, y) = ([0.0, 0.0, 0.0], 0.024, 0.006);
    SceneToml::new("yade-mini-heap", 3, o, [x, y, 0.06])
        .gravity([0.0, 0.0, -9.81])
        .glass(1e6)
        .material("steel", 7900.0, 1e6, 0.28)
        .material("mirror", 2500.0, 1e6, 0.25)
        .pair(
            "glass",
            "glass",
            0.5,
            0.5,
            "rolling_friction = 0.2\nrolling_model = \"cdt\"",
        )
        .pair(
            "glass",
            "steel",
            0.5,
            0.5,
            "rolling_friction = 0.5\nrolling_model = \"cdt\"",
        )
        .pair("glass", "mirror", 0.5, 0.0, "")
        .species("coarse", 0.002, "glass")
        .plane("floor", o, [0.0, 0.0, 1.0], "steel")
        .plane("front", o, [0.0, 1.0, 0.0], "steel")
        .plane("back", [0.0, y, 0.0], [0.0, -1.0, 0.0], "steel")
        .plane("symmetry", o, [1.0, 0.0, 0.0], "mirror")
        .plane("end", [x, 0.0, 0.0], [-1.0, 0.0, 0.0], "steel")
        .raw(
            r#"
[feed]
region = { min = [0.0011, 0.0011, 0.012], max = [0.0049, 0.0049, 0.016] }
coarse = "coarse"
rates = { coarse = 1000.0 }
velocity = [0.0, 0.0, -0.2]
stop = 0.15
tank = { clearance_min = 2.0, clearance_max = 5.0 }
[run]
time_step_fraction = 0.2
# room to settle: with the tank rule of the native engine (heap top from slow particles
# in contact) the last rolling sphere of seed 3 was still at 0.15 m/s at 0.6 s
duration = 1.0
seed = 3
output_interval = 0.1
settle = { kinetic_energy = 1e-7, after = 0.35 }
[analysis]
heap_line = { origin = [0.0, 0.003, 0.0], direction = [1.0, 0.0, 0.0] }
boxes = { count = 5, width = 0.006, depth = 0.004 }
"#,
        )
}

/// A binary pour (coarse 2 mm and fine 1.2 mm glass, E = 1e6 Pa, CDT rolling μr = 0.1)
/// at 6000 + 4000 per second into the fixture's 3 cm open glass box, the feed stopping at
/// `stop`, run until `duration` with frames every `output_interval` s (seed 7): the pour
/// of the determinism and checkpoint tests.
pub fn binary_pour(stop: f64, duration: f64, output_interval: f64) -> SceneToml {
    SceneToml::new("pour", 3, [0.0, 0.0, 0.0], [0.03, 0.03, 0.06])
        .material("glass", 2500.0, 1e6, 0.25)
        .pair(
            "glass",
            "glass",
            0.5,
            0.5,
            "rolling_friction = 0.1\nrolling_model = \"cdt\"",
        )
        .species("coarse", 0.002, "glass")
        .species("fine", 0.0012, "glass")
        .open_box([0.0, 0.0, 0.0], [0.03, 0.03, 0.06], "glass")
        .raw(&format!(
            "[feed]\nregion = {{ min = [0.002, 0.002, 0.035], max = [0.028, 0.028, 0.05] }}\n\
             coarse = \"coarse\"\nfine = \"fine\"\nrates = {{ coarse = 6000.0, fine = 4000.0 }}\n\
             velocity = [0.0, 0.0, -0.5]\nstop = {stop:?}\n\
             [run]\ntime_step_fraction = 0.2\nduration = {duration:?}\nseed = 7\noutput_interval = {output_interval:?}\n"
        ))
}

/// The rolling-hold incline: one 2 mm sphere (glass softened to E = 1e7 Pa, restitution
/// `e` (EDEM β), μ = 0.5, rolling friction μr = 0.3 of `model`) at rest on the horizontal floor z = 0,
/// with gravity 9.81 m/s² tilted by θ (tan θ = `tan_theta`) from the floor normal towards
/// +x, so the slope runs down towards +x. The sphere starts at its equilibrium overlap
/// under the normal load m g cos θ; the time step is `fraction` of the Rayleigh time and
/// frames come every `output_interval` s. The domain is small (10 cm × 1 cm) so that
/// LIGGGHTS' neighbour bins stay few.
pub fn incline_hold(
    dimension: u8,
    model: &str,
    e: f64,
    tan_theta: f64,
    fraction: f64,
    duration: f64,
    output_interval: f64,
) -> SceneToml {
    const G: f64 = 9.81;
    let (dia, r) = (0.002, 0.001);
    let th = tan_theta.atan();
    let (s, c) = th.sin_cos();
    let glass = Mat {
        youngs: 1e7,
        poisson: 0.25,
        density: 2500.0,
    };
    let kn = 4.0 / 3.0 * e_star(&glass) * f64::sqrt(r);
    let delta0 = (mass(&glass, dia) * G * c / kn).powf(2.0 / 3.0);
    SceneToml::new("rolling-hold", dimension, [-0.05, -0.005, -0.002], [0.05, 0.005, 0.01])
        .gravity([G * s, 0.0, -G * c])
        .glass(glass.youngs)
        .pair(
            "glass",
            "glass",
            e,
            0.5,
            &format!("rolling_friction = 0.3\nrolling_model = \"{model}\""),
        )
        .species("ball", dia, "glass")
        .plane("floor", [0.0; 3], [0.0, 0.0, 1.0], "glass")
        .raw(&format!(
            "[[particles]]\nspecies = \"ball\"\nposition = [0.0, 0.0, {:?}]\n\
             [run]\ntime_step_fraction = {fraction:?}\nduration = {duration:?}\noutput_interval = {output_interval:?}\n",
            r - delta0
        ))
}

/// One 2 mm glass sphere (E = 1e7 Pa, e = 0.5, sliding friction `mu`, rolling friction
/// `mu_r` with `model`) squeezed by four walls: the floor, a ceiling and the two x walls,
/// each overlapping it by 20 µm (0.02 N, 200 times its weight). It spins at ω_y = 1 rad/s
/// at t = 0, for 3 ms at Δt = `fraction` T_R. Every wall normal is perpendicular to ω, so
/// each wall's rolling torque acts on ω_y in full; with `mu` = 0 there are no tangential
/// springs and the rolling torques are the only torques. The scene of
/// `docs/measured/rolling-multicontact/probe.sh` (issue 14: μ = 0.5, 0.2 T_R).
pub fn squeezed_sphere(dimension: u8, model: &str, mu_r: f64, fraction: f64, mu: f64) -> SceneToml {
    let (d, d0) = (0.002, 2e-5);
    let (c, top) = (0.5 * d - d0, 2.0 * (0.5 * d - d0));
    SceneToml::new("squeezed", dimension, [-0.01; 3], [0.01; 3])
        .glass(1e7)
        .pair(
            "glass",
            "glass",
            0.5,
            mu,
            &format!("rolling_friction = {mu_r:?}\nrolling_model = \"{model}\""),
        )
        .species("ball", d, "glass")
        .plane("floor", [0.0; 3], [0.0, 0.0, 1.0], "glass")
        .plane("ceiling", [0.0, 0.0, top], [0.0, 0.0, -1.0], "glass")
        .plane("left", [0.0; 3], [1.0, 0.0, 0.0], "glass")
        .plane("right", [top, 0.0, 0.0], [-1.0, 0.0, 0.0], "glass")
        .raw(&format!(
            "[[particles]]\nspecies = \"ball\"\nposition = [{c:?}, 0.0, {c:?}]\nomega = [0.0, 1.0, 0.0]\n\
             [run]\ntime_step_fraction = {fraction:?}\nduration = 3e-3\n"
        ))
}

/// ω_y of the first particle after every native step of `sc`, to the end of its run.
pub fn omega_y_per_step<D: heapseg::math::Dim>(sc: &Scene) -> Vec<f64> {
    let mut sim = heapseg::dem::Sim::<D>::new(sc).unwrap();
    let mut w = Vec::new();
    while sim.time() < sc.run.duration - 0.5 * sim.dt() {
        sim.step().unwrap();
        w.push(sim.frame().particles[0].omega.unwrap()[1]);
    }
    w
}

/// Whether an external program a test needs is here (`present`). Absent, the test is
/// skipped with a message saying why, unless `CI` is set: CI installs every program the
/// tests use (`.ci/run`), so there a missing one fails the test instead of passing it.
pub fn require(present: bool, what: &str, test: &str) -> bool {
    if present {
        return true;
    }
    assert!(
        std::env::var_os("CI").is_none(),
        "{test}: {what} is not installed, but CI is set: CI must run this test"
    );
    eprintln!("{test}: SKIPPED: {what} not found (and CI is unset)");
    false
}

/// Send `kill -SIG` (`sig`: "TERM", "INT") to `child` and wait for it; its exit code and
/// standard error.
pub fn signal_and_wait(child: std::process::Child, sig: &str) -> (Option<i32>, String) {
    let st = std::process::Command::new("kill")
        .arg(format!("-{sig}"))
        .arg(child.id().to_string())
        .status()
        .unwrap();
    assert!(st.success(), "kill -{sig} failed");
    let o = child.wait_with_output().unwrap();
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}
