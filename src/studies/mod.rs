//! Studies: what users ask of the engines beyond one run — the calibration of rolling
//! friction against Table 3 ([`calibrate`]), the speed–accuracy trade ([`tradeoff`]), the
//! Table 1 segregation runs ([`segregation`]) and the DEM–SLM fit ([`slm_fit`]). They sit
//! above verification and use its ensembles and verdicts; domain data such as Table 3
//! live here, not in the CLI.

pub mod beds;
pub mod calibrate;
pub mod segregation;
pub mod slm_fit;
pub mod tradeoff;
