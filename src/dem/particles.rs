//! Structure-of-arrays particle state.
//!
//! Every particle of a kind (a species, or one size class of a polydisperse species) has
//! the kind's diameter and material (a scene has no per-particle size), so mass, moment
//! of inertia and their inverses live once per kind in [`Kind`], not once per particle
//! (32 bytes per particle less in 3D; issue 13). `species[i]` is the kind's index.
//! They are computed by the same expressions as before (`1/m`, `0.4 m r²`, `1/I`), so
//! the numbers are the same bits. So does the radius ([`Particles::radii`]; 8 bytes per
//! particle less).

use crate::math::{Dim, Vector};

/// `v.push(x)`, growing a full vector by 1/16 of its length (at least 16) instead of
/// doubling it: a pour inserts particles one by one between list builds, and doubling
/// would leave every array up to twice the size it needs (bytes per particle are counted
/// by capacity). A reallocation copies the vector, so a push costs 16 element copies on
/// average, against the thousands of steps between insertions.
#[inline]
pub fn push_lean<T>(v: &mut Vec<T>, x: T) {
    if v.len() == v.capacity() {
        v.reserve_exact(v.len() / 16 + 16);
    }
    v.push(x);
}

/// What all particles of one species share.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kind {
    pub radius: f64,
    pub mass: f64,
    pub inv_mass: f64,
    pub inertia: f64,
    pub inv_inertia: f64,
}

impl Kind {
    /// The kind of a sphere of `radius` and `mass` (inertia `D::inertia`).
    pub fn new<D: Dim>(radius: f64, mass: f64) -> Self {
        let inertia = D::inertia(mass, radius);
        Self {
            radius,
            mass,
            inv_mass: 1.0 / mass,
            inertia,
            inv_inertia: 1.0 / inertia,
        }
    }
}

/// The radii of all particles, read through their kinds.
#[derive(Debug, Clone, Copy)]
pub struct Radii<'a> {
    pub species: &'a [u16],
    pub kinds: &'a [Kind],
}

impl Radii<'_> {
    #[inline(always)]
    pub fn get(&self, i: usize) -> f64 {
        self.kinds[self.species[i] as usize].radius
    }
}

/// All particles, one array per quantity. Index order changes at every neighbour-list
/// rebuild (sorted by cell for locality); `id` is the stable identity.
#[derive(Debug, Clone, Default)]
pub struct Particles<D: Dim> {
    /// The engine numbers its particles from 0 ([`crate::dem::Sim`] refuses a scene past
    /// `u32::MAX`; frames carry them as u64).
    pub id: Vec<u32>,
    /// The kind's index (a scene has at most `u16::MAX` kinds).
    pub species: Vec<u16>,
    /// Per species (index: `species[i]`).
    pub kinds: Vec<Kind>,
    pub pos: Vec<D::V>,
    /// Full-step velocity between steps; the half-step velocity during the force pass.
    pub vel: Vec<D::V>,
    pub omega: Vec<D::A>,
    /// Predicted end-of-step velocities (used by the dashpots and CDT).
    pub vpred: Vec<D::V>,
    pub wpred: Vec<D::A>,
    pub force: Vec<D::V>,
    pub torque: Vec<D::A>,
    /// Position at the last neighbour-list build.
    pub pos_at_build: Vec<D::V>,
    /// In contact during the last force evaluation: with a rest-speed filter, finds the heap
    /// top under the feed tank.
    pub touched: Vec<bool>,
    /// Scratch: Σ μr |F_n| L over the particle's contacts (`cdt` only; else empty).
    pub cdt: Vec<f64>,
    /// Whether `cdt` is kept (a scene with a `cdt` rolling model).
    pub with_cdt: bool,
}

/// A new particle.
#[derive(Debug, Clone, Copy)]
pub struct NewParticle<D: Dim> {
    pub id: u32,
    pub species: u16,
    pub radius: f64,
    pub mass: f64,
    pub pos: D::V,
    pub vel: D::V,
    pub omega: D::A,
}

impl<D: Dim> Particles<D> {
    /// Empty, for species `kinds`; `cdt`: keep the CDT scratch array.
    pub fn new(cdt: bool, kinds: Vec<Kind>) -> Self {
        Self {
            id: Vec::new(),
            species: Vec::new(),
            kinds,
            pos: Vec::new(),
            vel: Vec::new(),
            omega: Vec::new(),
            vpred: Vec::new(),
            wpred: Vec::new(),
            force: Vec::new(),
            torque: Vec::new(),
            pos_at_build: Vec::new(),
            touched: Vec::new(),
            cdt: Vec::new(),
            with_cdt: cdt,
        }
    }

    pub fn len(&self) -> usize {
        self.id.len()
    }
    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }

    /// The kind of particle `i`.
    #[inline(always)]
    pub fn kind(&self, i: usize) -> &Kind {
        &self.kinds[self.species[i] as usize]
    }

    /// The radius of particle `i`.
    #[inline(always)]
    pub fn radius(&self, i: usize) -> f64 {
        self.radii().get(i)
    }

    /// Every particle's radius, by index (for the neighbour search).
    pub fn radii(&self) -> Radii<'_> {
        Radii {
            species: &self.species,
            kinds: &self.kinds,
        }
    }

    /// Room for `n` more particles, exactly (before pushing a known number of them).
    pub fn reserve_exact(&mut self, n: usize) {
        self.id.reserve_exact(n);
        self.species.reserve_exact(n);
        self.pos.reserve_exact(n);
        self.vel.reserve_exact(n);
        self.omega.reserve_exact(n);
        self.vpred.reserve_exact(n);
        self.wpred.reserve_exact(n);
        self.force.reserve_exact(n);
        self.torque.reserve_exact(n);
        self.pos_at_build.reserve_exact(n);
        self.touched.reserve_exact(n);
        if self.with_cdt {
            self.cdt.reserve_exact(n);
        }
    }

    /// Append `p`, whose radius and mass must be its species' (as [`Kind`] holds them).
    pub fn push(&mut self, p: NewParticle<D>) {
        let k = &self.kinds[p.species as usize];
        debug_assert!(k.radius == p.radius && k.mass == p.mass);
        push_lean(&mut self.id, p.id);
        push_lean(&mut self.species, p.species);
        push_lean(&mut self.pos, p.pos);
        push_lean(&mut self.vel, p.vel);
        push_lean(&mut self.omega, p.omega);
        push_lean(&mut self.vpred, p.vel);
        push_lean(&mut self.wpred, p.omega);
        push_lean(&mut self.force, D::V::zero());
        push_lean(&mut self.torque, D::A::zero());
        push_lean(&mut self.pos_at_build, p.pos);
        push_lean(&mut self.touched, false);
        if self.with_cdt {
            push_lean(&mut self.cdt, 0.0);
        }
    }

    /// Reorder: new index k holds old particle `perm[k]` (and drops the others). Only a
    /// list build calls it, and the build then sets `pos_at_build` to the positions, so
    /// that array is only resized here, not reordered.
    pub fn permute(&mut self, perm: &[u32]) {
        fn take<T: Copy + Send>(v: &mut Vec<T>, perm: &[u32]) {
            let out: Vec<T> = perm.iter().map(|&k| v[k as usize]).collect();
            *v = out;
        }
        let Self {
            id,
            species,
            pos,
            vel,
            omega,
            vpred,
            wpred,
            force,
            torque,
            pos_at_build,
            touched,
            ..
        } = self;
        // Two halves of about the same bytes, one per task (a list build is otherwise
        // serial here).
        super::team::join(
            || {
                take(id, perm);
                take(species, perm);
                take(pos, perm);
                take(vel, perm);
                take(omega, perm);
                take(touched, perm);
            },
            || {
                take(vpred, perm);
                take(wpred, perm);
                take(force, perm);
                take(torque, perm);
            },
        );
        pos_at_build.truncate(perm.len());
        pos_at_build.shrink_to_fit();
        if self.with_cdt {
            // scratch: recomputed by every force pass
            self.cdt.resize(perm.len(), 0.0);
        }
    }

    /// Bytes held per particle by these arrays (capacity, not length).
    pub fn bytes(&self) -> usize {
        use std::mem::size_of;
        let v = size_of::<D::V>();
        let a = size_of::<D::A>();
        self.id.capacity() * 4
            + self.species.capacity() * 2
            + self.kinds.capacity() * size_of::<Kind>()
            + (self.pos.capacity()
                + self.vel.capacity()
                + self.vpred.capacity()
                + self.force.capacity()
                + self.pos_at_build.capacity())
                * v
            + (self.omega.capacity() + self.wpred.capacity() + self.torque.capacity()) * a
            + self.touched.capacity()
            + self.cdt.capacity() * 8
    }
}
