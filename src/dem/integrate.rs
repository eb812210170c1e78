//! Time integration and the critical time steps.
//!
//! # Scheme: velocity Verlet with a velocity predictor for the dissipative forces
//! Per step Δt:
//!
//! 1. v_{n+½} = v_n + ½Δt a_n, x_{n+1} = x_n + Δt v_{n+½} (same for ω with the torques);
//! 2. forces at x_{n+1}. Springs depend on positions only, except the tangential history,
//!    which is advanced with the half-step contact velocity (the velocity that actually
//!    moved the particles, so δ_t is the midpoint-rule integral of V_t — second order).
//!    The dashpots (and CDT's ω̂) need the end-of-step velocity, which is not known yet:
//!    they use the prediction ṽ_{n+1} = v_{n+½} + ½Δt a_n, whose error is O(Δt²);
//! 3. v_{n+1} = v_{n+½} + ½Δt a_{n+1}.
//!
//! Without dissipation this is the symplectic velocity Verlet; with it the local error of
//! the velocity stays O(Δt³), so the scheme is second order overall
//! (`tests/dem_convergence.rs` measures the order). LIGGGHTS, by contrast, evaluates the
//! dashpots with v_{n+½}, which is first order in Δt.
//!
//! The time step and its critical limits (Rayleigh, Hertz) are derived once for every
//! engine in [`crate::model::plan`].
