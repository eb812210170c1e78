//! The batched pair loop (`dem::contact::batch`) computes every contact to the last bit as
//! the one-contact path (`contact::evaluate`, which walls use), for every rolling model, in
//! 3D and in the plane, with and without friction, on fresh and on lasting contacts, on a
//! batch of one model (SIMD lanes) and on a batch of mixed models (lane by lane), and in
//! every batch position. Random contacts cover sliding and sticking, zero relative spin,
//! and a fresh contact with no normal approach.

use heapseg::dem::Sim;
use heapseg::dem::contact::batch::{LANES, PairBatch, PairIn};
use heapseg::dem::contact::history::ContactState;
use heapseg::dem::contact::{ContactKin, ContactOut, ContactParams, add_epsd, evaluate};
use heapseg::math::{D2, D3, Dim, Vector};
use heapseg::scene::{RollingModel, load_any, parse_overrides};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn params(model: &str, mu_r: f64, mu: f64) -> ContactParams {
    let sets = parse_overrides(&[
        format!("pairs.glass/glass.rolling_model=\"{model}\""),
        format!("pairs.glass/glass.rolling_friction={mu_r}"),
        format!("pairs.glass/glass.friction={mu}"),
    ])
    .unwrap();
    let scene = load_any("bench-pour", &sets).unwrap();
    Sim::<D3>::new(&scene).unwrap().contact_params(0, 0).clone()
}

fn vec_of<D: Dim>(r: &mut ChaCha8Rng, scale: f64) -> D::V {
    D::from_comps([
        scale * r.random_range(-1.0..1.0),
        scale * r.random_range(-1.0..1.0),
        scale * r.random_range(-1.0..1.0),
    ])
}

fn ang_of<D: Dim>(r: &mut ChaCha8Rng, scale: f64) -> D::A {
    if r.random_bool(0.15) {
        return D::A::zero();
    }
    D::ang_from_comps([
        scale * r.random_range(-1.0..1.0),
        scale * r.random_range(-1.0..1.0),
        scale * r.random_range(-1.0..1.0),
    ])
}

/// A random touching pair, with its stored state.
fn contact<D: Dim>(r: &mut ChaCha8Rng) -> (PairIn<D>, D::A) {
    let ri = 1e-3 * r.random_range(0.5..1.5);
    let rj = 1e-3 * r.random_range(0.5..1.5);
    let delta = (ri + rj) * 10f64.powf(r.random_range(-6.0..-2.0));
    let mut dir = vec_of::<D>(r, 1.0);
    while dir.norm() < 0.1 {
        dir = vec_of::<D>(r, 1.0);
    }
    let d = dir * ((ri + rj - delta) / dir.norm());
    let fresh = r.random_bool(0.3);
    let still = r.random_bool(0.1);
    let dv = if still {
        D::V::zero()
    } else {
        vec_of::<D>(r, 0.3)
    };
    // stored displacements from far inside the Coulomb cone to far outside it
    let disp = if fresh {
        D::V::zero()
    } else {
        let scale = delta * 10f64.powf(r.random_range(-3.0..1.0));
        vec_of::<D>(r, scale)
    };
    let x = PairIn {
        d,
        dist2: d.norm_sq(),
        ri,
        rj,
        dv,
        dvp: dv + vec_of::<D>(r, 0.01),
        wi: ang_of::<D>(r, 50.0),
        wj: ang_of::<D>(r, 50.0),
        wpi: ang_of::<D>(r, 50.0),
        wpj: ang_of::<D>(r, 50.0),
        disp,
        fresh,
        // the share of the cdt-relative cap among 1 to 6 contacts
        share: 1.0 / f64::from(r.random_range(1u32..=6)),
    };
    (x, ang_of::<D>(r, 1e-6))
}

/// The one-contact path, with the kinematics the pair loop computed before the batch.
fn scalar<D: Dim>(
    p: &ContactParams,
    x: &PairIn<D>,
    roll: &mut D::A,
    need_mid: bool,
    dt: f64,
) -> (ContactOut<D>, D::V) {
    let dist = x.dist2.sqrt();
    let delta = (x.ri + x.rj) - dist;
    let n = x.d * (1.0 / dist);
    let (li, lj) = (x.ri - 0.5 * delta, x.rj - 0.5 * delta);
    let arm = x.wi * li + x.wj * lj;
    let arm_p = x.wpi * li + x.wpj * lj;
    let kin = ContactKin::<D> {
        n,
        delta,
        li,
        lj,
        v_mid: x.dv - D::cross_av(arm, n),
        v_pred: x.dvp - D::cross_av(arm_p, n),
        w_rel_mid: if need_mid { x.wi - x.wj } else { D::A::zero() },
        roll_share: x.share,
    };
    let mut state = if x.fresh {
        ContactState::default()
    } else {
        ContactState {
            touching: true,
            disp: x.disp,
        }
    };
    let out = evaluate(p, &kin, &mut state, roll, dt);
    (out, state.disp)
}

fn bits<D: Dim>(o: &ContactOut<D>) -> Vec<u64> {
    let mut b: Vec<u64> = D::to_comps(&o.f).iter().map(|v| v.to_bits()).collect();
    for a in [&o.ti, &o.tj] {
        b.extend(D::ang_to_comps(a).iter().map(|v| v.to_bits()));
    }
    b.push(o.cdt_i.to_bits());
    b.push(o.cdt_j.to_bits());
    b
}

fn check<D: Dim>(label: &str, p: &ContactParams, seed: u64) {
    let dt = 1e-5;
    let need_mid = matches!(p.rolling, RollingModel::Epsd | RollingModel::CdtRelative);
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    let mut compared = 0;
    // batches of every fill, so that every batch position and the lanes past `len` run
    for len in [1, 7, LANES - 1, LANES, LANES, 3] {
        let items: Vec<(PairIn<D>, D::A)> = (0..len).map(|_| contact::<D>(&mut r)).collect();
        for model in [Some(p.rolling), None] {
            let mut batch = PairBatch::<D>::default();
            for (x, _) in &items {
                batch.push(p, x);
            }
            batch.run(model, need_mid, dt);
            for (k, (x, roll0)) in items.iter().enumerate() {
                let mut roll_s = *roll0;
                let (want, disp_s) = scalar(p, x, &mut roll_s, need_mid, dt);
                let mut got = batch.out(k);
                let o = batch.law_out(k);
                let mut roll_b = *roll0;
                if p.rolling == RollingModel::Epsd {
                    add_epsd(
                        p,
                        batch.normal(k),
                        batch.w_rel(k),
                        &o,
                        x.fresh,
                        &mut roll_b,
                        dt,
                        &mut got,
                    );
                }
                assert_eq!(
                    bits(&got),
                    bits(&want),
                    "{label}, batch of {len} ({model:?}), lane {k}: {got:?} vs {want:?}"
                );
                if p.tangential.is_some() {
                    let db: Vec<u64> = o.disp[..D::DIM].iter().map(|v| v.to_bits()).collect();
                    let ds: Vec<u64> = D::to_comps(&disp_s)[..D::DIM]
                        .iter()
                        .map(|v| v.to_bits())
                        .collect();
                    assert_eq!(db, ds, "{label}, lane {k}: tangential displacement");
                }
                let (rb, rs) = (D::ang_to_comps(&roll_b), D::ang_to_comps(&roll_s));
                assert_eq!(
                    rb.map(f64::to_bits),
                    rs.map(f64::to_bits),
                    "{label}, lane {k}: rolling spring"
                );
                compared += 1;
            }
        }
    }
    assert!(compared > 100);
}

#[test]
fn batch_matches_the_scalar_law_bit_for_bit() {
    let cases = [
        ("cdt-relative", 0.3, 0.5),
        ("cdt", 0.3, 0.5),
        ("cdt-explicit", 0.3, 0.5),
        ("epsd", 0.3, 0.5),
        ("cdt-relative", 0.0, 0.5),
        ("cdt-relative", 0.3, 0.0),
        ("epsd", 0.3, 0.0),
    ];
    for (seed, (model, mu_r, mu)) in cases.into_iter().enumerate() {
        let p = params(model, mu_r, mu);
        let label = format!("{model} mu_r {mu_r} mu {mu}");
        check::<D3>(&format!("3D {label}"), &p, seed as u64);
        check::<D2>(&format!("2D {label}"), &p, 100 + seed as u64);
    }
}
