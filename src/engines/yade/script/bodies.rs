//! The bodies: the bookkeeping of body ids (`add_sphere`, `add_wall`), the walls
//! (`utils.wall` lines; facet walls' triangles in [`FACETS_FILE`], read by a loop) and the
//! initial particles.

use super::{Ctx, FACETS_FILE, axis_of, py, py_str, py3};
use crate::error::{Error, Result};
use crate::model::mesh::wall_triangles;
use crate::scene::Wall;
use std::fmt::Write as _;

/// Per-body tables and the functions that add spheres and walls to `O.bodies`.
const BOOKKEEPING: &str = r#"# heapseg bookkeeping per body id: kind ('s' sphere, 'w' wall), radius, YADE material id, heapseg particle id, species
KIND = {}
RAD = {}
MAT = {}
PID = {}
SPC = {}
SPHERES = []
WALLS = []
NEXT_PID = [0]

def add_sphere(sp, pos, vel, angvel):
    r, mid = SPECIES[sp]
    b = utils.sphere(pos, r, material=mid)
    b.state.vel = vel
    b.state.angVel = angvel
    if PLANAR:
        b.state.blockedDOFs = 'yXZ'
    i = O.bodies.append(b)
    KIND[i] = 's'; RAD[i] = r; MAT[i] = mid; PID[i] = NEXT_PID[0]; SPC[i] = sp
    NEXT_PID[0] += 1
    SPHERES.append(i)
    return i

def add_wall(b, mid, vel):
    b.state.vel = vel
    i = O.bodies.append(b)
    KIND[i] = 'w'; RAD[i] = 0.0; MAT[i] = mid
    WALLS.append(i)
    return i

"#;

/// Reads [`FACETS_FILE`] and checks the number of facets of every wall.
const FACET_READER: &str = r#"def heapseg_read_facets(path, counts):
    # {scene wall index: [(v1, v2, v3), ...]} from lines `wall x1 y1 z1 x2 y2 z2 x3 y3 z3`
    out = {}
    with open(path) as f:
        for line in f:
            if line.startswith('#') or not line.strip():
                continue
            x = line.split()
            c = [float(a) for a in x[1:]]
            if len(c) != 9:
                raise RuntimeError('heapseg: %s: expected a wall index and 9 coordinates, got %r' % (path, line))
            out.setdefault(int(x[0]), []).append(((c[0], c[1], c[2]), (c[3], c[4], c[5]), (c[6], c[7], c[8])))
    have = {k: len(v) for k, v in out.items()}
    if have != counts:
        raise RuntimeError('heapseg: %s holds %r facets per wall, expected %r' % (path, have, counts))
    return out

"#;

/// Writes the body bookkeeping (`KIND`, `RAD`, … tables, `add_sphere`, `add_wall`).
pub(super) fn write_bookkeeping(c: &mut Ctx) {
    c.s.push_str(BOOKKEEPING);
}

/// A scene wall as YADE bodies.
enum WallBodies {
    /// `utils.wall(position, axis, sense)`.
    Plane {
        position: f64,
        axis: usize,
        sense: i32,
    },
    /// Facets (empty: the wall does not cut the domain).
    Facets(Vec<crate::model::mesh::Triangle>),
}

/// The YADE bodies of `wall`, adding its mapping row.
fn wall_bodies(c: &mut Ctx, wall: &Wall) -> WallBodies {
    let scene = c.scene;
    match wall {
        Wall::Plane { point, normal, .. } => {
            if let Some(k) = axis_of(*normal) {
                c.map(
                    "walls (kind = \"plane\", axis-aligned)",
                    "utils.wall(position, axis, sense = sign of the normal)",
                );
                let sense = if normal[k] > 0.0 { 1 } else { -1 };
                return WallBodies::Plane {
                    position: point[k],
                    axis: k,
                    sense,
                };
            }
            c.map(
                "walls (kind = \"plane\", tilted)",
                "facets of the plane clipped to the domain",
            );
            WallBodies::Facets(wall_triangles(scene, wall))
        }
        Wall::Rectangle { .. } => {
            c.map("walls (kind = \"rectangle\")", "2 facets");
            WallBodies::Facets(wall_triangles(scene, wall))
        }
        Wall::Cylinder { .. } => {
            c.map(
                "walls (kind = \"cylinder\")",
                "facets (vertex radius r·2/(1+cos(π/n)), faceting error ≤ 1 % of the smallest radius)",
            );
            WallBodies::Facets(wall_triangles(scene, wall))
        }
        Wall::Cone { .. } => {
            c.map(
                "walls (kind = \"cone\")",
                "facets (vertex radius r·2/(1+cos(π/n)), faceting error ≤ 1 % of the smallest radius)",
            );
            WallBodies::Facets(wall_triangles(scene, wall))
        }
    }
}

/// A coordinate of [`FACETS_FILE`]: [`py`]'s shortest round-trip form (Python's `float`
/// reads it back exactly; non-finite values in the form `float` accepts).
fn side_num(x: f64) -> String {
    if x.is_finite() { py(x) } else { format!("{x}") }
}

/// Writes the walls section: a `utils.wall` line per axis-aligned plane and, for the
/// other walls, their triangles to [`FACETS_FILE`] plus a `utils.facet` loop each.
pub(super) fn write_walls(c: &mut Ctx) {
    let scene = c.scene;
    let mut walls: Vec<(String, WallBodies)> = Vec::new();
    for (wi, wall) in scene.walls.iter().enumerate() {
        let label = wall
            .name()
            .map(|n| format!("walls[{wi}] `{n}` ({})", wall.kind()))
            .unwrap_or_else(|| format!("walls[{wi}] ({})", wall.kind()));
        let bodies = wall_bodies(c, wall);
        if matches!(&bodies, WallBodies::Facets(t) if t.is_empty()) {
            c.warnings
                .push(format!("{label}: does not cut the domain; left out"));
        }
        walls.push((label, bodies));
    }
    // the side file: one line per facet, `wall x1 y1 z1 x2 y2 z2 x3 y3 z3`
    let mut ft = String::new();
    let mut counts: Vec<String> = Vec::new();
    for (wi, (_, b)) in walls.iter().enumerate() {
        if let WallBodies::Facets(tris) = b
            && !tris.is_empty()
        {
            counts.push(format!("{wi}: {}", tris.len()));
            for t in tris {
                let xs: Vec<String> = t.iter().flatten().map(|&x| side_num(x)).collect();
                let _ = writeln!(ft, "{wi} {}", xs.join(" "));
            }
        }
    }
    let w = &mut c.s;
    if !scene.walls.is_empty() {
        let _ = writeln!(w, "# walls");
    }
    if !counts.is_empty() {
        c.any_facet = true;
        w.push_str(FACET_READER);
        let _ = writeln!(
            w,
            "FACETS = heapseg_read_facets({}, {{{}}})",
            py_str(FACETS_FILE),
            counts.join(", ")
        );
        let head = format!(
            "# heapseg facet walls of scene `{}`: wall x1 y1 z1 x2 y2 z2 x3 y3 z3\n",
            scene.name
        );
        c.files.push((FACETS_FILE.to_string(), head + &ft));
    }
    for (wi, (label, b)) in walls.iter().enumerate() {
        let mid = c.wall_mat[wi];
        let vel = py3(scene.walls[wi].velocity());
        match b {
            WallBodies::Plane {
                position,
                axis,
                sense,
            } => {
                c.any_wall = true;
                let _ = writeln!(
                    w,
                    "add_wall(utils.wall({}, axis={axis}, sense={sense}, material={mid}), {mid}, {vel})  # {label}",
                    py(*position)
                );
            }
            WallBodies::Facets(tris) if !tris.is_empty() => {
                let _ = writeln!(w, "# {label}: {} facets from {FACETS_FILE}", tris.len());
                let _ = writeln!(w, "for v in FACETS[{wi}]:");
                let _ = writeln!(
                    w,
                    "    add_wall(utils.facet(v, material={mid}, wire=False), {mid}, {vel})"
                );
            }
            WallBodies::Facets(_) => {}
        }
    }
    if c.any_facet {
        c.map(
            "walls (facets)",
            format!(
                "triangles in {FACETS_FILE} (wall index, 9 coordinates per line), per wall: for v in FACETS[i]: utils.facet(v, material, wire=False)"
            ),
        );
    }
    if scene.walls.iter().any(|x| x.velocity() != [0.0; 3]) {
        c.map(
            "walls.velocity",
            "state.vel of the (non-dynamic) wall bodies; NewtonIntegrator moves them",
        );
    }
    if !scene.walls.is_empty() {
        let _ = writeln!(c.s);
    }
}

/// Writes the initial particles (`add_sphere(...)` per scene particle).
pub(super) fn write_particles(c: &mut Ctx) -> Result<()> {
    let scene = c.scene;
    if scene.particles.is_empty() {
        return Ok(());
    }
    let planar = scene.dimension == 2;
    let w = &mut c.s;
    let _ = writeln!(w, "# particles at t = 0");
    for (k, p) in scene.particles.iter().enumerate() {
        let si = scene.species_index(&p.species).ok_or_else(|| {
            Error::Input(format!(
                "particles[{k}].species = {}: no such species",
                p.species
            ))
        })?;
        let mut pos = p.position;
        let mut vel = p.velocity;
        let mut om = p.omega;
        if planar {
            pos[1] = scene.plane_y();
            vel[1] = 0.0;
            om[0] = 0.0;
            om[2] = 0.0;
        }
        let _ = writeln!(
            w,
            "add_sphere({si}, {}, {}, {})",
            py3(pos),
            py3(vel),
            py3(om)
        );
    }
    let _ = writeln!(w);
    c.map(
        "particles",
        "utils.sphere(position, radius, material) + state.vel, state.angVel",
    );
    Ok(())
}
