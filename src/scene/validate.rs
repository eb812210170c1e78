//! Semantic validation of a scene: every out-of-range or inconsistent value becomes a
//! message that names the key path, the value, and what would be valid. All problems
//! are collected, not just the first.

use super::*;

fn fmt3(v: [f64; 3]) -> String {
    format!("[{}, {}, {}]", v[0], v[1], v[2])
}

fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

struct V {
    p: Vec<String>,
}

impl V {
    fn push(&mut self, s: String) {
        self.p.push(s);
    }
    fn finite3(&mut self, key: &str, v: [f64; 3]) -> bool {
        if v.iter().all(|x| x.is_finite()) {
            true
        } else {
            self.push(format!(
                "{key} = {}: every component must be a finite number",
                fmt3(v)
            ));
            false
        }
    }
    fn positive(&mut self, key: &str, v: f64, unit: &str) -> bool {
        if v.is_finite() && v > 0.0 {
            true
        } else {
            self.push(format!("{key} = {v}: must be a positive number ({unit})"));
            false
        }
    }
    fn non_negative(&mut self, key: &str, v: f64, unit: &str) -> bool {
        if v.is_finite() && v >= 0.0 {
            true
        } else {
            self.push(format!("{key} = {v}: must be a number ≥ 0 ({unit})"));
            false
        }
    }
    fn name(&mut self, key: &str, s: &str) {
        let ok = !s.is_empty()
            && s.chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
        if !ok {
            self.push(format!(
                "{key} = \"{s}\": must be a non-empty name of ASCII letters, digits, '-' and '_'"
            ));
        }
    }
    fn nonzero_dir(&mut self, key: &str, v: [f64; 3]) -> bool {
        if self.finite3(key, v) && norm(v) > 0.0 {
            true
        } else {
            if v.iter().all(|x| x.is_finite()) {
                self.push(format!("{key} = {}: must be a non-zero vector", fmt3(v)));
            }
            false
        }
    }
}

/// All problems of a parsed scene, each a complete message. Empty when valid.
pub fn validate(s: &Scene) -> Vec<String> {
    let mut v = V { p: Vec::new() };
    let dom_ok = check_top_level(&mut v, s);
    check_materials(&mut v, s);
    check_species(&mut v, s, dom_ok);
    check_pairs(&mut v, s);
    check_walls(&mut v, s);
    check_particles(&mut v, s, dom_ok);
    if let Some(f) = &s.feed {
        validate_feed(&mut v, s, f, dom_ok);
    }
    check_run(&mut v, s);
    check_analysis(&mut v, s);
    v.p
}

/// Name, dimension, plane, domain and gravity; returns whether the domain bounds are finite.
fn check_top_level(v: &mut V, s: &Scene) -> bool {
    v.name("name", &s.name);
    if s.dimension != 2 && s.dimension != 3 {
        v.push(format!(
            "dimension = {}: must be 3 (spheres in space) or 2 (planar: centres in a plane)",
            s.dimension
        ));
    }
    if let Some(y) = s.plane_y {
        if s.dimension != 2 {
            v.push(format!(
                "plane_y = {y}: only a planar scene (dimension = 2) has a plane; remove it or set dimension = 2"
            ));
        } else if !(y > s.domain.min[1] && y < s.domain.max[1]) {
            v.push(format!(
                "plane_y = {y}: must lie inside the domain's y range ({}, {})",
                s.domain.min[1], s.domain.max[1]
            ));
        }
    }

    // Domain.
    let dom_ok = v.finite3("domain.min", s.domain.min) & v.finite3("domain.max", s.domain.max);
    if dom_ok {
        for (k, axis) in ["x", "y", "z"].iter().enumerate() {
            if s.domain.min[k] >= s.domain.max[k] {
                v.push(format!(
                    "domain.min[{k}] = {} ≥ domain.max[{k}] = {}: the {axis} range must have min < max",
                    s.domain.min[k], s.domain.max[k]
                ));
            }
        }
    }
    if v.finite3("gravity", s.gravity) && s.dimension == 2 && s.gravity[1] != 0.0 {
        v.push(format!(
            "gravity = {}: a planar scene moves in the x–z plane, so gravity[1] must be 0",
            fmt3(s.gravity)
        ));
    }
    dom_ok
}

/// Materials: names, density, elastic modulus and Poisson ratio.
fn check_materials(v: &mut V, s: &Scene) {
    if s.materials.is_empty() {
        v.push("materials: at least one [[materials]] entry is required".into());
    }
    for (i, m) in s.materials.iter().enumerate() {
        let key = format!("materials[{i}]");
        v.name(&format!("{key}.name"), &m.name);
        if s.materials[..i].iter().any(|o| o.name == m.name) {
            v.push(format!(
                "{key}.name = \"{}\": a material of this name is already defined; names must be unique",
                m.name
            ));
        }
        v.positive(&format!("{key}.density"), m.density, "kg/m³");
        match (m.youngs_modulus, m.shear_modulus) {
            (Some(_), Some(_)) => v.push(format!(
                "{key}: give either youngs_modulus or shear_modulus, not both (the other follows from poisson_ratio)"
            )),
            (None, None) => v.push(format!(
                "{key}: needs youngs_modulus or shear_modulus (Pa); note the report's Table 2 \"shear modulus\" 7e10 Pa is glass's Young's modulus"
            )),
            (Some(e), None) => {
                v.positive(&format!("{key}.youngs_modulus"), e, "Pa");
            }
            (None, Some(g)) => {
                v.positive(&format!("{key}.shear_modulus"), g, "Pa");
            }
        }
        if !(m.poisson_ratio.is_finite() && m.poisson_ratio >= 0.0 && m.poisson_ratio < 0.5) {
            v.push(format!(
                "{key}.poisson_ratio = {}: must be in [0, 0.5)",
                m.poisson_ratio
            ));
        }
    }
}

/// Species: names, diameter, material and fit in the domain.
fn check_species(v: &mut V, s: &Scene, dom_ok: bool) {
    if s.species.is_empty() {
        v.push("species: at least one [[species]] entry is required".into());
    }
    for (i, sp) in s.species.iter().enumerate() {
        let key = format!("species[{i}]");
        v.name(&format!("{key}.name"), &sp.name);
        if s.species[..i].iter().any(|o| o.name == sp.name) {
            v.push(format!(
                "{key}.name = \"{}\": a species of this name is already defined; names must be unique",
                sp.name
            ));
        }
        v.positive(&format!("{key}.diameter"), sp.diameter, "m");
        check_size_spread(v, &key, sp);
        if s.material(&sp.material).is_none() {
            v.push(unknown_material(
                &format!("{key}.material"),
                &sp.material,
                s,
            ));
        }
        if dom_ok && sp.diameter.is_finite() {
            let smallest = (0..3)
                .map(|k| s.domain.max[k] - s.domain.min[k])
                .fold(f64::INFINITY, f64::min);
            if sp.diameter >= smallest && smallest > 0.0 {
                v.push(format!(
                    "{key}.diameter = {}: larger than the domain's smallest extent {smallest} m",
                    sp.diameter
                ));
            }
        }
    }
}

/// Polydispersity: `size_spread` in (0, 0.5), `size_classes` 2–64 and only with a spread.
fn check_size_spread(v: &mut V, key: &str, sp: &Species) {
    if let Some(x) = sp.size_spread
        && !(x > 0.0 && x < Species::MAX_SIZE_SPREAD)
    {
        v.push(format!(
            "{key}.size_spread = {x}: must be in (0, {}) (the relative half-width of the diameters, e.g. 0.1 for ±10 %); leave it out for one diameter",
            Species::MAX_SIZE_SPREAD
        ));
    }
    if let Some(k) = sp.size_classes {
        if sp.size_spread.is_none() {
            v.push(format!(
                "{key}.size_classes = {k}: only with size_spread (the classes divide the spread); set size_spread or remove size_classes"
            ));
        } else if !(2..=Species::MAX_SIZE_CLASSES).contains(&k) {
            v.push(format!(
                "{key}.size_classes = {k}: must be 2–{} (default {})",
                Species::MAX_SIZE_CLASSES,
                Species::DEFAULT_SIZE_CLASSES
            ));
        }
    }
}

/// Material pairs: materials, uniqueness, restitution, friction, and pairs missing for touching materials.
fn check_pairs(v: &mut V, s: &Scene) {
    for (i, p) in s.pairs.iter().enumerate() {
        let key = format!("pairs[{i}]");
        for (k, m) in p.materials.iter().enumerate() {
            if s.material(m).is_none() {
                v.push(unknown_material(&format!("{key}.materials[{k}]"), m, s));
            }
        }
        if s.pairs[..i]
            .iter()
            .any(|o| o.matches(&p.materials[0], &p.materials[1]))
        {
            v.push(format!(
                "{key}.materials = [\"{}\", \"{}\"]: this pair is already defined; each pair once",
                p.materials[0], p.materials[1]
            ));
        }
        if !(p.restitution.is_finite() && p.restitution > 0.0 && p.restitution <= 1.0) {
            v.push(format!(
                "{key}.restitution = {}: must be in (0, 1]",
                p.restitution
            ));
        }
        v.non_negative(
            &format!("{key}.friction"),
            p.friction,
            "coefficient of sliding friction",
        );
        if v.non_negative(
            &format!("{key}.rolling_friction"),
            p.rolling_friction,
            "coefficient of rolling friction",
        ) && p.rolling_friction > 0.0
            && p.rolling_model == RollingModel::None
        {
            v.push(format!(
                "{key}.rolling_friction = {}: rolling_model is \"none\", so this would be ignored; set rolling_model to \"cdt\", \"cdt-relative\", \"epsd\" or \"cdt-explicit\", or rolling_friction to 0",
                p.rolling_friction
            ));
        }
        check_cdt_switches(v, &key, p);
        if p.rolling_friction > 1.0 && p.rolling_friction.is_finite() {
            v.push(format!(
                "{key}.rolling_friction = {}: must be at most 1 (a torque arm longer than the radius)",
                p.rolling_friction
            ));
        }
    }
    check_cdt_explicit_alone(v, s);
    if s.materials.iter().all(|m| !m.name.is_empty()) {
        for (a, b) in s.pairs_in_use() {
            if s.material(&a).is_some() && s.material(&b).is_some() && s.pair(&a, &b).is_none() {
                v.push(format!(
                    "pairs: no entry for materials [\"{a}\", \"{b}\"], which touch in this scene; add a [[pairs]] with materials = [\"{a}\", \"{b}\"]"
                ));
            }
        }
    }
}

/// The CDT switches (`rolling_arm`, `rolling_load`, `rolling_omega`) of one pair: only
/// the CDT models read them (and `epsd` reads `rolling_load`, the load of its cap), and
/// `cdt-explicit` has no relative-ω form; `rolling_stiffness` is read by `epsd` alone.
fn check_cdt_switches(v: &mut V, key: &str, p: &crate::scene::Pair) {
    let m = p.rolling_model;
    let set = [
        (
            "rolling_arm",
            p.rolling_arm.map(|a| match a {
                crate::scene::RollingArm::Contact => "contact",
                crate::scene::RollingArm::RStar => "r-star",
            }),
        ),
        (
            "rolling_load",
            p.rolling_load.map(|l| match l {
                crate::scene::RollingLoad::Total => "total",
                crate::scene::RollingLoad::Elastic => "elastic",
            }),
        ),
        (
            "rolling_omega",
            p.rolling_omega.map(|o| match o {
                crate::scene::RollingOmega::Own => "own",
                crate::scene::RollingOmega::Relative => "relative",
            }),
        ),
    ];
    if let Some(k) = p.rolling_stiffness
        && m != RollingModel::Epsd
    {
        v.push(format!(
            "{key}.rolling_stiffness = \"{}\": only the epsd rolling model reads it (the stiffness of its spring), and rolling_model is \"{}\"; remove it or set rolling_model to \"epsd\"",
            match k {
                crate::scene::RollingStiffness::Overlap => "overlap",
                crate::scene::RollingStiffness::Reference => "reference",
            },
            m.as_str()
        ));
    }
    for (name, val) in set {
        let Some(val) = val else { continue };
        // epsd reads rolling_load too: the load of its cap, total (its default) or elastic
        let read = m.is_cdt() || (m == RollingModel::Epsd && name == "rolling_load");
        if !read {
            let (readers, valid) = if name == "rolling_load" {
                (
                    "only the CDT rolling models and epsd read it",
                    "\"cdt\", \"cdt-relative\", \"cdt-explicit\" or \"epsd\"",
                )
            } else {
                (
                    "only the CDT rolling models read it",
                    "\"cdt\", \"cdt-relative\" or \"cdt-explicit\"",
                )
            };
            v.push(format!(
                "{key}.{name} = \"{val}\": {readers}, and rolling_model is \"{}\"; remove it or set rolling_model to {valid}",
                m.as_str()
            ));
        } else if m == RollingModel::CdtExplicit && name == "rolling_omega" && val == "relative" {
            v.push(format!(
                "{key}.rolling_omega = \"relative\": rolling_model \"cdt-explicit\" is the literal Eq. 35 with the particle's own ω; valid: \"own\" (for relative ω use \"cdt-relative\")"
            ));
        }
    }
}

/// `cdt-explicit` and the limited own-ω CDT both sum their magnitudes per particle, so
/// one scene runs one of them.
fn check_cdt_explicit_alone(v: &mut V, s: &Scene) {
    use crate::scene::RollingOmega;
    let runs = |p: &&crate::scene::Pair| p.effective_rolling() != RollingModel::None;
    let explicit = s
        .pairs
        .iter()
        .filter(runs)
        .find(|p| p.effective_rolling() == RollingModel::CdtExplicit);
    let limited = s.pairs.iter().filter(runs).find(|p| {
        p.effective_rolling() != RollingModel::CdtExplicit
            && p.cdt_switches()
                .is_some_and(|c| c.omega == RollingOmega::Own)
    });
    if let (Some(e), Some(l)) = (explicit, limited) {
        v.push(format!(
            "pairs {}/{}: rolling_model = \"cdt-explicit\", but pairs {}/{} run the own-ω \"cdt\" law with its limiter; both act per particle, so a scene uses one of them (set both pairs to \"cdt-explicit\" or neither)",
            e.materials[0], e.materials[1], l.materials[0], l.materials[1]
        ));
    }
}

/// Walls: material, velocity and the geometry of each kind.
fn check_walls(v: &mut V, s: &Scene) {
    for (i, w) in s.walls.iter().enumerate() {
        let key = format!("walls[{i}]");
        if s.material(w.material()).is_none() {
            v.push(unknown_material(
                &format!("{key}.material"),
                w.material(),
                s,
            ));
        }
        v.finite3(&format!("{key}.velocity"), w.velocity());
        match w {
            Wall::Plane { point, normal, .. } => {
                v.finite3(&format!("{key}.point"), *point);
                v.nonzero_dir(&format!("{key}.normal"), *normal);
            }
            Wall::Rectangle {
                corner,
                edge_a,
                edge_b,
                ..
            } => {
                v.finite3(&format!("{key}.corner"), *corner);
                let a = v.nonzero_dir(&format!("{key}.edge_a"), *edge_a);
                let b = v.nonzero_dir(&format!("{key}.edge_b"), *edge_b);
                if a && b && norm(cross(*edge_a, *edge_b)) <= 1e-12 * norm(*edge_a) * norm(*edge_b)
                {
                    v.push(format!(
                        "{key}: edge_a = {} and edge_b = {} are parallel; a rectangle needs two independent edges",
                        fmt3(*edge_a),
                        fmt3(*edge_b)
                    ));
                }
            }
            Wall::Cylinder {
                base, axis, radius, ..
            } => {
                v.finite3(&format!("{key}.base"), *base);
                v.nonzero_dir(&format!("{key}.axis"), *axis);
                v.positive(&format!("{key}.radius"), *radius, "m");
            }
            Wall::Cone {
                base,
                axis,
                radius_base,
                radius_top,
                ..
            } => {
                v.finite3(&format!("{key}.base"), *base);
                v.nonzero_dir(&format!("{key}.axis"), *axis);
                let a = v.non_negative(&format!("{key}.radius_base"), *radius_base, "m");
                let b = v.non_negative(&format!("{key}.radius_top"), *radius_top, "m");
                if a && b && radius_base == radius_top {
                    v.push(format!(
                        "{key}: radius_base = radius_top = {radius_base}: that is a cylinder; use kind = \"cylinder\""
                    ));
                }
            }
        }
    }
}

/// Initial particles: species, finite state, inside the domain, planar constraints and overlaps.
fn check_particles(v: &mut V, s: &Scene, dom_ok: bool) {
    let planar_y = s.plane_y();
    for (i, p) in s.particles.iter().enumerate() {
        let key = format!("particles[{i}]");
        let sp = s.species_by_name(&p.species);
        if sp.is_none() {
            let names: Vec<&str> = s.species.iter().map(|x| x.name.as_str()).collect();
            v.push(format!(
                "{key}.species = \"{}\": no such species; defined: {}",
                p.species,
                names.join(", ")
            ));
        }
        if let Some(sp) = sp
            && sp.polydisperse()
        {
            v.push(format!(
                "{key}.species = \"{}\": a polydisperse species (size_spread) is only fed, not placed as an initial particle (which of its diameters would it have?); give the initial particles a species with one diameter",
                p.species
            ));
        }
        let pos_ok = v.finite3(&format!("{key}.position"), p.position);
        v.finite3(&format!("{key}.velocity"), p.velocity);
        v.finite3(&format!("{key}.omega"), p.omega);
        if pos_ok && dom_ok && !s.domain.contains(p.position) {
            v.push(format!(
                "{key}.position = {}: outside the domain {} – {}",
                fmt3(p.position),
                fmt3(s.domain.min),
                fmt3(s.domain.max)
            ));
        }
        if s.dimension == 2 && pos_ok && (p.position[1] - planar_y).abs() > 1e-12 {
            v.push(format!(
                "{key}.position[1] = {}: a planar scene keeps centres in the plane y = {planar_y}",
                p.position[1]
            ));
        }
        if s.dimension == 2 && (p.velocity[1] != 0.0 || p.omega[0] != 0.0 || p.omega[2] != 0.0) {
            v.push(format!(
                "{key}: a planar scene allows only in-plane velocity (velocity[1] = 0) and rotation about y (omega[0] = omega[2] = 0)"
            ));
        }
        if let Some(sp) = sp {
            for (j, q) in s.particles[..i].iter().enumerate() {
                if let Some(sq) = s.species_by_name(&q.species) {
                    let d = norm([
                        p.position[0] - q.position[0],
                        p.position[1] - q.position[1],
                        p.position[2] - q.position[2],
                    ]);
                    if d < sp.radius() + sq.radius() {
                        v.push(format!(
                            "{key}.position = {}: overlaps particles[{j}] (centre distance {d} m < sum of radii {} m)",
                            fmt3(p.position),
                            sp.radius() + sq.radius()
                        ));
                    }
                }
            }
        }
    }
}

/// Run control: duration, time step, output interval, settle criterion, skin, and that there are particles.
fn check_run(v: &mut V, s: &Scene) {
    let r = &s.run;
    v.positive("run.duration", r.duration, "s");
    match (r.time_step, r.time_step_fraction) {
        (Some(_), Some(_)) => v.push(
            "run: give either time_step (s) or time_step_fraction (of the Rayleigh time), not both"
                .into(),
        ),
        (None, None) => v.push(
            "run: needs time_step (s) or time_step_fraction (of the Rayleigh time of the smallest species, e.g. 0.2)".into(),
        ),
        (Some(dt), None) => {
            if v.positive("run.time_step", dt, "s")
                && let Some((tr, name)) = s.rayleigh_time().filter(|(t, _)| t.is_finite())
                    && dt > tr && !r.force_time_step {
                        v.push(format!(
                            "run.time_step = {dt:e} s: above the Rayleigh time {tr:e} s of the smallest species \"{name}\"; use at most {tr:e} s (typically 0.1–0.3 of it), or set run.force_time_step = true"
                        ));
                    }
        }
        (None, Some(fr)) => {
            if v.positive("run.time_step_fraction", fr, "fraction of the Rayleigh time")
                && fr > 1.0
                && !r.force_time_step
            {
                let tr = s.rayleigh_time().map(|t| t.0).unwrap_or(f64::NAN);
                v.push(format!(
                    "run.time_step_fraction = {fr}: a step of {:e} s is above the Rayleigh time {tr:e} s; must be in (0, 1] (typically 0.1–0.3), or set run.force_time_step = true",
                    fr * tr
                ));
            }
        }
    }
    // A valid fraction of a degenerate Rayleigh time (a density or diameter so small
    // that it underflows) gives no usable step.
    if let (None, Some(fr)) = (r.time_step, r.time_step_fraction)
        && fr.is_finite()
        && fr > 0.0
        && let Some((tr, name)) = s.rayleigh_time()
        && !tr.is_nan()
        && !(tr.is_finite() && tr > 0.0 && (fr * tr) > 0.0)
    {
        v.push(format!(
            "run.time_step_fraction = {fr}: the Rayleigh time of species \"{name}\" is {tr:e} s, which gives no usable time step; check its diameter and its material's density and modulus"
        ));
    }
    if v.non_negative(
        "run.output_interval",
        r.output_interval,
        "s; 0 writes only the final frame",
    ) && r.duration.is_finite()
        && r.output_interval > r.duration
    {
        v.push(format!(
            "run.output_interval = {}: longer than run.duration = {}; use at most the duration, or 0 for the final frame only",
            r.output_interval, r.duration
        ));
    }
    if let Some(st) = &r.settle {
        v.positive("run.settle.kinetic_energy", st.kinetic_energy, "J");
        if let Some(a) = st.after {
            v.non_negative("run.settle.after", a, "s");
        }
    }
    if let Some(k) = r.skin
        && !(k.is_finite() && k > 0.0 && k <= 1.0)
    {
        v.push(format!(
            "run.skin = {k}: must be in (0, 1] (fraction of the smallest diameter)"
        ));
    }
    if let Some(k) = r.skin_max
        && !(1..=16).contains(&k)
    {
        v.push(format!(
            "run.skin_max = {k}: must be a whole number from 1 (every particle the same skin) to 16 (default 7)"
        ));
    }
    if let Some(k) = r.checkpoint_interval
        && !(k.is_finite() && k > 0.0)
    {
        v.push(format!(
            "run.checkpoint_interval = {k}: must be a positive number of simulated seconds (e.g. 0.1); leave it out for one checkpoint every 10 minutes of wall time"
        ));
    }
    if s.feed.is_none() && s.particles.is_empty() {
        v.push("scene has no particles: add a [feed] or [[particles]]".into());
    }
    // Absurd but valid-looking numbers: refused with the estimate before anything runs.
    // Only when the rest is valid (the estimate needs a time step and feed rates).
    if v.p.is_empty()
        && !r.force_cost
        && let Some(c) = super::cost::cost_estimate(s)
    {
        use super::cost::{MAX_PARTICLE_STEPS, MAX_PARTICLES, human_duration};
        let big = |x: f64| {
            if x.is_finite() {
                format!("{x:.3e}")
            } else {
                "more than 1.8e308".to_string()
            }
        };
        let what = format!(
            "run.duration = {:?} s at a time step of {:e} s is {} steps; with {} particles (initial plus all the feed schedules) that is {} particle-steps, {} of the native engine",
            r.duration,
            r.duration / c.steps,
            big(c.steps),
            big(c.particles),
            big(c.particle_steps),
            if c.native_seconds.is_finite() {
                format!("about {}", human_duration(c.native_seconds))
            } else {
                "longer than any machine runs".to_string()
            }
        );
        if c.particles.is_nan() || c.particles > MAX_PARTICLES {
            v.push(format!(
                "{what}: more than {MAX_PARTICLES:e} particles; shorten the feed (feed.stop, run.duration) or lower its rate, or set run.force_cost = true"
            ));
        } else if c.particle_steps.is_nan() || c.particle_steps > MAX_PARTICLE_STEPS {
            v.push(format!(
                "{what}: above the limit of {MAX_PARTICLE_STEPS:e} particle-steps; shorten run.duration, or set run.force_cost = true"
            ));
        }
    }
}

/// Analysis: heap line and measurement boxes.
fn check_analysis(v: &mut V, s: &Scene) {
    if let Some(a) = &s.analysis {
        let h = &a.heap_line;
        v.finite3("analysis.heap_line.origin", h.origin);
        if v.nonzero_dir("analysis.heap_line.direction", h.direction) {
            let up = s.gravity.map(|g| -g);
            let gu = norm(up);
            if gu > 0.0 {
                let d = h.direction;
                let c = (d[0] * up[0] + d[1] * up[1] + d[2] * up[2]) / (norm(d) * gu);
                if c.abs() > 1e-9 {
                    v.push(format!(
                        "analysis.heap_line.direction = {}: must be horizontal (perpendicular to gravity)",
                        fmt3(d)
                    ));
                }
            }
        }
        if let (Some(t), Some(e)) = (h.top, h.toe)
            && !(t.is_finite() && e.is_finite() && t >= 0.0 && e > t)
        {
            v.push(format!(
                    "analysis.heap_line: top = {t}, toe = {e}: need 0 ≤ top < toe (horizontal distances from origin)"
                ));
        }
        if a.boxes.count < 2 {
            v.push(format!(
                "analysis.boxes.count = {}: need at least 2 boxes for a segregation index (report: 10)",
                a.boxes.count
            ));
        }
        v.positive("analysis.boxes.width", a.boxes.width, "m; report: 0.010");
        v.positive("analysis.boxes.depth", a.boxes.depth, "m; report: 0.006");
    }
}

fn unknown_material(key: &str, name: &str, s: &Scene) -> String {
    let names: Vec<&str> = s.materials.iter().map(|m| m.name.as_str()).collect();
    format!(
        "{key} = \"{name}\": no such material; defined: {}",
        if names.is_empty() {
            "(none)".to_string()
        } else {
            names.join(", ")
        }
    )
}

/// Feed: region, species, rates, timing, placement room and tank.
fn validate_feed(v: &mut V, s: &Scene, f: &Feed, dom_ok: bool) {
    let r = f.region;
    let reg_ok = check_feed_region(v, s, &r, dom_ok);
    let coarse = check_feed_species(v, s, f);
    check_feed_rates(v, f);
    v.finite3("feed.velocity", f.velocity);
    v.non_negative("feed.start", f.start, "s");
    if let Some(stop) = f.stop {
        if !(stop.is_finite() && stop > f.start) {
            v.push(format!(
                "feed.stop = {stop}: must be after feed.start = {}",
                f.start
            ));
        } else if s.run.duration.is_finite() && stop > s.run.duration {
            v.push(format!(
                "feed.stop = {stop}: after the end of the run (run.duration = {}); shorten it or lengthen the run",
                s.run.duration
            ));
        }
    }
    if s.run.duration.is_finite() && f.start >= s.run.duration && f.start.is_finite() {
        v.push(format!(
            "feed.start = {}: at or after the end of the run (run.duration = {})",
            f.start, s.run.duration
        ));
    }
    if let (Some(c), true) = (coarse, reg_ok) {
        let thin: Vec<usize> = (0..3)
            .filter(|&k| !(s.dimension == 2 && k == 1))
            .filter(|&k| r.max[k] - r.min[k] < c.diameter)
            .collect();
        if thin.len() > 1 || (s.dimension == 2 && !thin.is_empty() && thin != [2]) {
            v.push(format!(
                "feed.region = {} – {}: narrower than one coarse diameter ({} m) in more than the vertical; particles cannot be placed",
                fmt3(r.min),
                fmt3(r.max),
                c.diameter
            ));
        }
    }
    if let Some(t) = &f.tank {
        check_feed_tank(v, t);
    }
}

/// Feed region: finite, ordered, inside the domain and (planar) containing the plane; returns whether finite.
fn check_feed_region(v: &mut V, s: &Scene, r: &Region, dom_ok: bool) -> bool {
    let reg_ok = v.finite3("feed.region.min", r.min) & v.finite3("feed.region.max", r.max);
    if reg_ok {
        for k in 0..3 {
            if r.min[k] > r.max[k] {
                v.push(format!(
                    "feed.region.min[{k}] = {} > feed.region.max[{k}] = {}: min must not exceed max",
                    r.min[k], r.max[k]
                ));
            }
        }
        if dom_ok && !(s.domain.contains(r.min) && s.domain.contains(r.max)) {
            v.push(format!(
                "feed.region = {} – {}: must lie inside the domain {} – {}",
                fmt3(r.min),
                fmt3(r.max),
                fmt3(s.domain.min),
                fmt3(s.domain.max)
            ));
        }
        if s.dimension == 2 {
            let y = s.plane_y();
            if !(r.min[1] <= y && y <= r.max[1]) {
                v.push(format!(
                    "feed.region: y range [{}, {}] must contain the plane y = {y} of this planar scene",
                    r.min[1], r.max[1]
                ));
            }
        }
    }
    reg_ok
}

/// Feed species: coarse and fine exist, differ, and fine is smaller; returns the coarse species.
fn check_feed_species<'a>(v: &mut V, s: &'a Scene, f: &Feed) -> Option<&'a Species> {
    let coarse = s.species_by_name(&f.coarse);
    if coarse.is_none() {
        v.push(unknown_species("feed.coarse", &f.coarse, s));
    }
    let fine = match &f.fine {
        Some(n) => {
            let sp = s.species_by_name(n);
            if sp.is_none() {
                v.push(unknown_species("feed.fine", n, s));
            }
            if *n == f.coarse {
                v.push(format!(
                    "feed.fine = \"{n}\": the same species as feed.coarse; a binary feed needs two species"
                ));
            }
            sp
        }
        None => None,
    };
    if let (Some(c), Some(fi)) = (coarse, fine)
        && fi.diameter >= c.diameter
    {
        v.push(format!(
                "feed.fine = \"{}\" (diameter {} m) is not smaller than feed.coarse = \"{}\" (diameter {} m); swap them",
                fi.name, fi.diameter, c.name, c.diameter
            ));
    }
    coarse
}

/// Feed rates: mixing ratio and either a volume rate or per-species particle rates.
fn check_feed_rates(v: &mut V, f: &Feed) {
    if let Some(m) = f.mixing_ratio {
        if !(m.is_finite() && m > 0.0 && m < 1.0) {
            v.push(format!("feed.mixing_ratio = {m}: must be in (0, 1)"));
        }
        if f.fine.is_none() {
            v.push(format!(
                "feed.mixing_ratio = {m}: a mixing ratio needs a fine species; set feed.fine"
            ));
        }
        if f.rates.is_some() {
            v.push(format!(
                "feed.mixing_ratio = {m}: feed.rates already fixes the mixture; give mixing_ratio with volume_rate, or rates alone"
            ));
        }
    }
    match (f.volume_rate, &f.rates) {
        (Some(_), Some(_)) => v.push(
            "feed: give either volume_rate (m³/s, with mixing_ratio) or rates (particles per second), not both".into(),
        ),
        (None, None) => v.push(
            "feed: needs volume_rate (net solid volume, m³/s; Table 1: 3.17e-6) or rates = { coarse = …, fine = … } (particles per second)".into(),
        ),
        (Some(q), None) => {
            v.positive("feed.volume_rate", q, "m³/s");
            if f.fine.is_some() && f.mixing_ratio.is_none() {
                v.push("feed: a binary feed with volume_rate needs mixing_ratio (mass fraction of fines, Eq. 91)".into());
            }
        }
        (None, Some(rt)) => {
            v.non_negative("feed.rates.coarse", rt.coarse, "particles per second");
            v.non_negative("feed.rates.fine", rt.fine, "particles per second");
            if rt.fine > 0.0 && f.fine.is_none() {
                v.push(format!(
                    "feed.rates.fine = {}: no fine species; set feed.fine",
                    rt.fine
                ));
            }
            if rt.coarse + rt.fine <= 0.0 && rt.coarse.is_finite() && rt.fine.is_finite() {
                v.push("feed.rates: coarse + fine must be above 0".into());
            }
        }
    }
}

/// Feed tank: clearances positive and ordered.
fn check_feed_tank(v: &mut V, t: &Tank) {
    let a = v.positive(
        "feed.tank.clearance_min",
        t.clearance_min,
        "coarse diameters; report: 2",
    );
    let b = v.positive(
        "feed.tank.clearance_max",
        t.clearance_max,
        "coarse diameters; report: 5",
    );
    if a && b && t.clearance_min > t.clearance_max {
        v.push(format!(
            "feed.tank: clearance_min = {} > clearance_max = {}; need min ≤ max (report: 2 and 5)",
            t.clearance_min, t.clearance_max
        ));
    }
}

fn unknown_species(key: &str, name: &str, s: &Scene) -> String {
    let names: Vec<&str> = s.species.iter().map(|m| m.name.as_str()).collect();
    format!(
        "{key} = \"{name}\": no such species; defined: {}",
        if names.is_empty() {
            "(none)".to_string()
        } else {
            names.join(", ")
        }
    )
}
