//! The feed: heapseg's schedule written to [`FEED_FILE`], the script's reader of it, the
//! moving tank and the `heapseg_feed()` insertion runner.

use super::{Ctx, FEED_FILE, axis_of, py, py_str, py3};
use crate::error::Result;
use std::fmt::Write as _;

/// The feed state, the tank update and the insertion runner (`heapseg_feed()`).
const FEED_RUNNERS: &str = r#"FEED_STATE = {'next': 0, 'offset': 0.0, 'retries': 0, 'dropped': 0, 'inserted': 0, 'pending': []}

def heapseg_tank():
    # heap top: highest sphere under the region's footprint that is in contact now and slower than sqrt(g d_c)
    top = -float('inf')
    for i in SPHERES:
        b = O.bodies[i]
        v = b.state.vel
        if v[0] * v[0] + v[1] * v[1] + v[2] * v[2] > REST_V2:
            continue
        p = b.state.pos
        if not (REGION_MIN[0] <= p[0] <= REGION_MAX[0] and (PLANAR or REGION_MIN[1] <= p[1] <= REGION_MAX[1])):
            continue
        if not any(I.isReal for I in b.intrs()):  # intrs() also lists potential (AABB) pairs
            continue
        top = max(top, p[2] + RAD[i])
    if top > -float('inf'):
        bottom = REGION_MIN[2] + FEED_STATE['offset']
        if bottom - top < TANK[0]:
            FEED_STATE['offset'] = top + TANK[1] - REGION_MIN[2]

def heapseg_feed():
    # native rule (dem::sim insert_due): a due particle's first try is its free flight from
    # the scheduled time (less than a step); one whose place is taken waits at the feed
    # region and is tried again every step at its feed position and velocity, without
    # holding up later ones, and is dropped when still blocked RETRY_LIMIT after its time
    t = O.time
    st = FEED_STATE
    k = st['next']
    due = k < len(FEED) and FEED[k][0] <= t + 1e-12 * t
    if not due and not st['pending']:
        return
    if TANK is not None:
        heapseg_tank()
    queue = [(j, True) for j in st['pending']]
    st['pending'] = []
    while k < len(FEED) and FEED[k][0] <= t + 1e-12 * t:
        queue.append((k, False))
        k += 1
    st['next'] = k
    g = GRAVITY
    for j, retry in queue:
        t0, sp, x, y, z, vx, vy, vz = FEED[j]
        s = 0.0 if retry else t - t0
        pos = (x + vx * s + 0.5 * g[0] * s * s, y + vy * s + 0.5 * g[1] * s * s, z + vz * s + 0.5 * g[2] * s * s + st['offset'])
        vel = (vx + g[0] * s, vy + g[1] * s, vz + g[2] * s)
        r = SPECIES[sp][0]
        blocked = False
        for i in SPHERES:
            q = O.bodies[i].state.pos
            c = r + RAD[i]
            if (q[0] - pos[0]) ** 2 + (q[1] - pos[1]) ** 2 + (q[2] - pos[2]) ** 2 < c * c:
                blocked = True
                break
        if blocked:
            st['retries'] += 1
            if t - t0 > RETRY_LIMIT:
                st['dropped'] += 1
            else:
                st['pending'].append(j)
            continue
        add_sphere(sp, pos, vel, (0.0, 0.0, 0.0))
        st['inserted'] += 1

"#;

/// Writes the feed section: the schedule to [`FEED_FILE`], its reader, the region and
/// tank constants, and the insertion runner; sets `c.feed_count` (also without a feed).
pub(super) fn write_feed(c: &mut Ctx) -> Result<()> {
    let scene = c.scene;
    let feed = crate::model::feed::plan(scene)?;
    let feed_count = feed.insertions.len();
    c.feed_count = feed_count;
    let Some(fd) = &scene.feed else {
        return Ok(());
    };
    let mut ft = String::new();
    let _ = writeln!(
        ft,
        "# heapseg feed schedule for scene `{}`: time species x y z vx vy vz (before the tank offset)",
        scene.name
    );
    for ins in &feed.insertions {
        let _ = writeln!(
            ft,
            "{} {} {} {} {} {} {} {}",
            py(ins.time),
            ins.species,
            py(ins.position[0]),
            py(ins.position[1]),
            py(ins.position[2]),
            py(ins.velocity[0]),
            py(ins.velocity[1]),
            py(ins.velocity[2])
        );
    }
    c.files.push((FEED_FILE.to_string(), ft));
    if feed.dropped > 0 {
        c.warnings.push(format!(
            "feed: {} insertions could not be placed before the feed stopped (the same as the native engine)",
            feed.dropped
        ));
    }
    let reg = fd.region;
    let g = scene.gravity;
    let gmag = c.gmag();
    let tank = fd
        .tank
        .filter(|_| gmag > 0.0 && axis_of(g) == Some(2) && g[2] < 0.0);
    if fd.tank.is_some() && tank.is_none() {
        c.warnings.push("feed.tank: the moving tank needs gravity along −z; the insertion region stays where it is".into());
    }
    let dc = scene
        .species_by_name(&fd.coarse)
        .map(|x| x.diameter)
        .unwrap_or(0.0);
    let w = &mut c.s;
    let _ = writeln!(
        w,
        "# feed: {feed_count} particles from heapseg's schedule ({FEED_FILE})"
    );
    let _ = writeln!(w, "FEED = []");
    let _ = writeln!(w, "with open({}) as f:", py_str(FEED_FILE));
    let _ = writeln!(w, "    for line in f:");
    let _ = writeln!(w, "        if line.startswith('#') or not line.strip():");
    let _ = writeln!(w, "            continue");
    let _ = writeln!(w, "        x = line.split()");
    let _ = writeln!(
        w,
        "        FEED.append((float(x[0]), int(x[1]), float(x[2]), float(x[3]), float(x[4]), float(x[5]), float(x[6]), float(x[7])))"
    );
    let _ = writeln!(w, "if len(FEED) != {feed_count}:");
    let _ = writeln!(
        w,
        "    raise RuntimeError('heapseg: {FEED_FILE} holds %d insertions, expected {feed_count}' % len(FEED))"
    );
    let _ = writeln!(w, "REGION_MIN = {}", py3(reg.min));
    let _ = writeln!(w, "REGION_MAX = {}", py3(reg.max));
    match tank {
        Some(t) => {
            let _ = writeln!(
                w,
                "TANK = ({}, {})  # clearance_min, clearance_max in m",
                py(t.clearance_min * dc),
                py(t.clearance_max * dc)
            );
            let _ = writeln!(
                w,
                "REST_V2 = {}  # (rest speed sqrt(g d_c))^2, m^2/s^2",
                py((g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt() * dc)
            );
        }
        None => {
            let _ = writeln!(w, "TANK = None");
        }
    }
    let _ = writeln!(
        w,
        "RETRY_LIMIT = {}  # s: a blocked particle is dropped this long after its time",
        py(crate::dem::sim::RETRY_LIMIT)
    );
    w.push_str(FEED_RUNNERS);
    if tank.is_some() {
        c.map(
            "feed.tank",
            "tank offset updated before each insertion batch (native rule), added to z",
        );
    }
    c.map(
        "feed (region, rates, velocity, start, stop, seed)",
        format!("heapseg's schedule in {FEED_FILE}, inserted by a PyRunner (not SpheresFactory)"),
    );
    Ok(())
}
