//! Ensemble statistics: DEM results are chaotic, so only statistics over seeds compare.

use serde::{Deserialize, Serialize};

/// Two-sided 97.5 % quantile of Student's t for `dof` degrees of freedom.
pub fn t975(dof: usize) -> f64 {
    const T: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042,
    ];
    match dof {
        0 => f64::INFINITY,
        d if d <= 30 => T[d - 1],
        _ => 1.960,
    }
}

/// Mean and 95 % confidence half-width of a sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MeanCi {
    #[serde(with = "nan_as_null")]
    pub mean: f64,
    /// Half-width of the 95 % confidence interval of the mean (Student t); for a single
    /// value, 1.96 × its own standard error if one was given, else NaN.
    #[serde(with = "nan_as_null")]
    pub ci95: f64,
    /// Sample standard deviation (n − 1).
    #[serde(with = "nan_as_null")]
    pub sd: f64,
    pub n: usize,
}

impl MeanCi {
    /// Statistics of `values`; `own_se` is the standard error of a single value (used
    /// when n = 1).
    pub fn of(values: &[f64], own_se: Option<f64>) -> Self {
        let n = values.len();
        if n == 0 {
            return Self {
                mean: f64::NAN,
                ci95: f64::NAN,
                sd: f64::NAN,
                n,
            };
        }
        let mean = values.iter().sum::<f64>() / n as f64;
        if n == 1 {
            return Self {
                mean,
                ci95: own_se.map(|s| 1.96 * s).unwrap_or(f64::NAN),
                sd: f64::NAN,
                n,
            };
        }
        let sd = (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n as f64 - 1.0)).sqrt();
        let ci = t975(n - 1) * sd / (n as f64).sqrt();
        // Never claim more certainty than a single measurement's own error allows.
        let floor = own_se.map(|s| 1.96 * s / (n as f64).sqrt()).unwrap_or(0.0);
        Self {
            mean,
            ci95: ci.max(floor),
            sd,
            n,
        }
    }
}

/// JSON has no NaN: write it as `null` and read `null` back as NaN.
pub mod nan_as_null {
    use serde::{Deserialize, Deserializer, Serializer};
    pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        if v.is_finite() {
            s.serialize_f64(*v)
        } else {
            s.serialize_none()
        }
    }
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_and_ci_by_hand() {
        // values 1, 2, 3: mean 2, sd 1, CI = 4.303 / √3.
        let m = MeanCi::of(&[1.0, 2.0, 3.0], None);
        assert_eq!(m.mean, 2.0);
        assert!((m.sd - 1.0).abs() < 1e-15);
        assert!((m.ci95 - 4.303 / 3f64.sqrt()).abs() < 1e-12);
        let one = MeanCi::of(&[5.0], Some(0.5));
        assert_eq!(one.ci95, 0.98);
        assert!(MeanCi::of(&[], None).mean.is_nan());
    }
}
