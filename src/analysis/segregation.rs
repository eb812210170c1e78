//! Segregation index, Eqs. 94–95 of the report.
//!
//! I_s = σ / M_i with σ² = Σ_j (M_j − M_i)² / (N_s − 1): the deviation is taken about
//! the *feed* mixing ratio M_i (not about the sample mean), with N_s − 1 in the
//! denominator exactly as Eq. 95 writes it. Both the DEM analysis and the SLM use this
//! one function on their 10 sampling boxes, so their indices compare.

use crate::error::{Error, Result};

/// Segregation index of the box mixing ratios `m` against the feed ratio `mi`.
///
/// Errors when fewer than two samples are given (σ is undefined for N_s = 1), when
/// `mi` is not in (0, 1), or when a sample is not finite.
pub fn segregation_index(m: &[f64], mi: f64) -> Result<f64> {
    if m.len() < 2 {
        return Err(Error::Input(format!(
            "segregation index needs at least 2 sampling boxes, got {}",
            m.len()
        )));
    }
    if !(mi > 0.0 && mi < 1.0) {
        return Err(Error::Input(format!(
            "segregation index: feed mixing ratio M_i = {mi}: must be in (0, 1)"
        )));
    }
    if let Some((j, v)) = m.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(Error::Input(format!(
            "segregation index: box {} has mixing ratio {v}: must be finite",
            j + 1
        )));
    }
    let ss: f64 = m.iter().map(|mj| (mj - mi).powi(2)).sum();
    Ok((ss / (m.len() as f64 - 1.0)).sqrt() / mi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uniform_profile_at_feed_ratio_has_zero_index() {
        assert_eq!(segregation_index(&[0.2; 10], 0.2).unwrap(), 0.0);
    }

    #[test]
    fn hand_computed_case() {
        // M = [0.3, 0.1], M_i = 0.2: σ² = (0.01 + 0.01)/1 = 0.02, I_s = √0.02 / 0.2.
        let is = segregation_index(&[0.3, 0.1], 0.2).unwrap();
        assert!((is - 0.02f64.sqrt() / 0.2).abs() < 1e-12);
        // All fines in the first of 10 boxes at M_i = 0.1: M_1 = 1, others 0.
        let mut m = [0.0; 10];
        m[0] = 1.0;
        let is = segregation_index(&m, 0.1).unwrap();
        let expect = ((0.81 + 9.0 * 0.01) / 9.0f64).sqrt() / 0.1;
        assert!((is - expect).abs() < 1e-12);
    }

    #[test]
    fn bad_inputs_are_refused() {
        assert!(segregation_index(&[0.1], 0.1).is_err());
        assert!(segregation_index(&[0.1, 0.2], 0.0).is_err());
        assert!(segregation_index(&[0.1, f64::NAN], 0.1).is_err());
    }
}
