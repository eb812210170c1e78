//! Times the neighbour-list build on a frame (a settled heap; issue 13): `cargo run --release
//! --example list_build -- FRAME.csv [BUILDS] [SKIN_FRACTION]`.
use heapseg::dem::neighbor::{Allowance, Grid, NONE, build_pairs, sort_by_cell};
use heapseg::dem::particles::{Kind, Radii};
use heapseg::math::D3;
use nalgebra::Vector3;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let text = std::fs::read_to_string(&a[1]).unwrap();
    let builds: usize = a.get(2).map(|s| s.parse().unwrap()).unwrap_or(50);
    let skin_f: f64 = a.get(3).map(|s| s.parse().unwrap()).unwrap_or(0.1);
    let mut radii: Vec<f64> = Vec::new();
    let mut pos = Vec::new();
    let mut species = Vec::new();
    for l in text
        .lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with("id"))
    {
        let c: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
        let r = c[2];
        let s = match radii.iter().position(|&q| q == r) {
            Some(k) => k,
            None => {
                radii.push(r);
                radii.len() - 1
            }
        };
        species.push(s as u16);
        pos.push(Vector3::new(c[3], c[4], c[5]));
    }
    let kinds: Vec<Kind> = radii.iter().map(|&r| Kind::new::<D3>(r, 1.0)).collect();
    let (r_min, r_max) = radii
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &r| (a.min(r), b.max(r)));
    let skin = skin_f * 2.0 * r_min;
    let grid = Grid::new::<D3>(&pos, 2.0 * r_max + skin);
    let perm = sort_by_cell::<D3>(&grid, &pos);
    let pos: Vec<_> = perm.iter().map(|&k| pos[k as usize]).collect();
    let species: Vec<u16> = perm.iter().map(|&k| species[k as usize]).collect();
    let t = std::time::Instant::now();
    let mut pairs = 0;
    for _ in 0..builds {
        let grid = Grid::new::<D3>(&pos, 2.0 * r_max + skin);
        let list = build_pairs::<D3>(
            grid,
            &pos,
            Radii {
                species: &species,
                kinds: &kinds,
            },
            Allowance::uniform(skin),
            |_, _| NONE,
            |_, _, _| Vector3::zeros(),
            None,
        );
        pairs = list.slots.len();
    }
    let s = t.elapsed().as_secs_f64();
    println!(
        "{} particles, {} pairs, {} builds: {:.1} µs per build, {:.1} ns per particle",
        pos.len(),
        pairs,
        builds,
        1e6 * s / builds as f64,
        1e9 * s / (builds * pos.len()) as f64
    );
}
