//! The run control: the engine list, the script's full-precision frame writer and the run
//! loop (chunks, progress lines, frames, the settle test, the stop marker).

use super::{Ctx, FINAL_FRAME, FRAME_DIR, PROGRESS_PREFIX, STOP_MARKER, py, py_str};
use std::fmt::Write as _;

/// The frame writer (`heapseg_write`), kinetic energy and removal of escaped particles.
const OUTPUT_FUNCTIONS: &str = r#"# output: heapseg's own full-precision writer (yade.export.text writes %g)
def heapseg_write(path):
    tmp = path + '.tmp'
    with open(tmp, 'w') as f:
        f.write('# heapseg yade frame v1\n')
        f.write('# time=%.17g step=%d particles=%d\n' % (O.time, O.iter, len(SPHERES)))
        f.write('id species radius x y z vx vy vz wx wy wz\n')
        for i in SPHERES:
            s = O.bodies[i].state
            p, v, a = s.pos, s.vel, s.angVel
            f.write('%d %d %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g\n' % (PID[i], SPC[i], RAD[i], p[0], p[1], p[2], v[0], v[1], v[2], a[0], a[1], a[2]))
    os.replace(tmp, path)

def heapseg_ke():
    e = 0.0
    for i in SPHERES:
        s = O.bodies[i].state
        e += 0.5 * s.mass * s.vel.squaredNorm() + 0.5 * s.inertia[0] * s.angVel.squaredNorm()
    return e

REMOVED = [0]
def heapseg_remove_outside():
    keep = []
    for i in SPHERES:
        p = O.bodies[i].state.pos
        if all(DOMAIN_MIN[k] <= p[k] <= DOMAIN_MAX[k] for k in range(3)):
            keep.append(i)
        else:
            O.bodies.erase(i)
            REMOVED[0] += 1
    SPHERES[:] = keep

"#;

/// Writes the engine list (feed runner, collider, interaction loop, rolling runner,
/// integrator, optional `VTKRecorder`).
pub(super) fn write_engines(c: &mut Ctx) {
    let scene = c.scene;
    let dmin = 2.0 * c.rmin();
    let skin = scene.run.skin.unwrap_or(0.1) * dmin;
    let mut bo1 = vec!["Bo1_Sphere_Aabb()"];
    let mut ig2 = vec!["Ig2_Sphere_Sphere_ScGeom()"];
    if c.any_wall {
        bo1.push("Bo1_Wall_Aabb()");
        ig2.push("Ig2_Wall_Sphere_ScGeom()");
    }
    if c.any_facet {
        bo1.push("Bo1_Facet_Aabb()");
        ig2.push("Ig2_Facet_Sphere_ScGeom()");
    }
    let out_steps = c.out_steps();
    let vtk = c.opts.vtk && out_steps > 0;
    let w = &mut c.s;
    let _ = writeln!(w, "# engines");
    let _ = writeln!(w, "O.engines = [");
    if scene.feed.is_some() {
        let _ = writeln!(
            w,
            "    PyRunner(command='heapseg_feed()', iterPeriod=1, label='feed'),"
        );
    }
    let _ = writeln!(w, "    ForceResetter(),");
    let _ = writeln!(
        w,
        "    InsertionSortCollider([{}], verletDist={}),",
        bo1.join(", "),
        py(skin)
    );
    let _ = writeln!(
        w,
        "    InteractionLoop([{}], [ip2], [law]),",
        ig2.join(", ")
    );
    if c.rolling {
        let _ = writeln!(
            w,
            // initRun: a PyRunner skips iteration 0 unless told, and a contact made
            // real there would keep the Ip2 defaults for two steps
            "    PyRunner(command='heapseg_roll()', iterPeriod=1, initRun=True, label='roll'),"
        );
    }
    let _ = writeln!(w, "    NewtonIntegrator(damping=0.0, gravity=GRAVITY),");
    if vtk {
        let _ = writeln!(
            w,
            "    VTKRecorder(fileName='vtk/heapseg-', recorders=['spheres', 'velocity'], iterPeriod={out_steps}),"
        );
    }
    let _ = writeln!(w, "]");
    if vtk {
        let _ = writeln!(w, "os.makedirs('vtk', exist_ok=True)");
    }
    let _ = writeln!(w);
    c.map(
        "run.skin",
        format!("InsertionSortCollider(verletDist = {})", py(skin)),
    );
    c.map("gravity", "NewtonIntegrator(damping = 0, gravity = g)");
    if vtk {
        c.map("(--vtk)", "VTKRecorder(spheres, velocity)");
    }
}

/// Writes the output functions: the frame writer, kinetic energy, removal of particles
/// that left the domain.
pub(super) fn write_output(c: &mut Ctx) {
    c.s.push_str(OUTPUT_FUNCTIONS);
}

/// Writes the run loop: output and chunk lengths, the settle test, the final frame and
/// the feed / removal / stop marker lines.
pub(super) fn write_run_loop(c: &mut Ctx) {
    let scene = c.scene;
    let (steps, out_steps) = (c.steps, c.out_steps());
    let chunk = if out_steps > 0 {
        out_steps.min((steps / 50).max(1))
    } else {
        (steps / 50).max(1)
    };
    let settle = scene.run.settle.map(|st| {
        let after = st.after.unwrap_or_else(|| {
            scene
                .feed
                .as_ref()
                .map(|f| f.stop_time(&scene.run))
                .unwrap_or(0.0)
        });
        (st.kinetic_energy, after)
    });
    let w = &mut c.s;
    let _ = writeln!(w, "OUT_STEPS = {out_steps}");
    let _ = writeln!(w, "CHUNK = {chunk}");
    match settle {
        Some((ke, after)) => {
            let _ = writeln!(
                w,
                "SETTLE = ({}, {})  # kinetic energy (J), not before (s)",
                py(ke),
                py(after)
            );
        }
        None => {
            let _ = writeln!(w, "SETTLE = None");
        }
    }
    let _ = writeln!(w, "stop = 'duration'");
    let _ = writeln!(w, "frame = 0");
    let _ = writeln!(w, "next_out = OUT_STEPS");
    let _ = writeln!(w, "while O.iter < STEPS:");
    let _ = writeln!(w, "    n = min(CHUNK, STEPS - O.iter)");
    let _ = writeln!(w, "    if OUT_STEPS > 0:");
    let _ = writeln!(w, "        n = min(n, next_out - O.iter)");
    let _ = writeln!(
        w,
        "    for _ in range(n):  # O.run(n, True) polls with ~40 ms latency per call"
    );
    let _ = writeln!(w, "        O.step()");
    let _ = writeln!(w, "    heapseg_remove_outside()");
    let _ = writeln!(w, "    ke = heapseg_ke()");
    let _ = writeln!(
        w,
        "    print('{PROGRESS_PREFIX}%d time=%.17g particles=%d ke=%.17g' % (O.iter, O.time, len(SPHERES), ke), flush=True)"
    );
    let _ = writeln!(w, "    if OUT_STEPS > 0 and O.iter >= next_out:");
    let _ = writeln!(w, "        frame += 1");
    let _ = writeln!(
        w,
        "        heapseg_write('{FRAME_DIR}/frame_%05d.txt' % frame)"
    );
    let _ = writeln!(w, "        next_out += OUT_STEPS");
    let _ = writeln!(
        w,
        "    if SETTLE is not None and O.time >= SETTLE[1] and ke < SETTLE[0]:"
    );
    let _ = writeln!(w, "        stop = 'settled'");
    let _ = writeln!(w, "        break");
    let _ = writeln!(w, "heapseg_write({})", py_str(FINAL_FRAME));
    if scene.feed.is_some() {
        let _ = writeln!(
            w,
            "print('heapseg: feed inserted=%d retries=%d dropped=%d offset=%.17g' % (FEED_STATE['inserted'], FEED_STATE['retries'], FEED_STATE['dropped'], FEED_STATE['offset']), flush=True)"
        );
    }
    let _ = writeln!(w, "print('heapseg: removed=%d' % REMOVED[0], flush=True)");
    let _ = writeln!(w, "print('{STOP_MARKER}' + stop, flush=True)");
    if settle.is_some() {
        c.map(
            "run.settle",
            "after each chunk: stop when t ≥ after and KE (translational + rotational) < threshold",
        );
    }
    c.map("(final frame)", format!("heapseg_write('{FINAL_FRAME}')"));
}
