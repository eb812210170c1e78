//! The report's parameter tables 4–7 as presets, converted to SI.
//!
//! The tables are in cm, cm/s and cm³/s; here 1 cm = 10⁻² m, 1 cm/s = 10⁻² m/s,
//! 1 cm³/s = 10⁻⁶ m³/s. Tables 4 and 6 (2D) give no angle of repose: 30° is used, the
//! value of Tables 5 and 7. Tables 5 (3D) gives no apparatus depth and Table 4/6 no
//! feeder opening; a preset run in the other dimension (`--dimension`) takes the
//! missing geometry from Table 7 (w = 3 cm, opening 0.8 cm). No table gives ε_sp:
//! ε_sp = ε_s (the reading of Eq. 83). End and output times are not in the report
//! (Figs. 18–29 are not available to us); they are chosen so the fronts of the fines
//! are still on the heap line.

use super::params::{Dimension, Numerics, Penetration, SlmParams};
use crate::error::{Error, Result};

const CM: f64 = 1e-2;
const CM3: f64 = 1e-6;

/// Names of the presets.
pub const NAMES: [&str; 4] = ["table4", "table5", "table6", "table7"];

/// A preset by name, in its own dimension or in `dimension` if given.
pub fn preset(name: &str, dimension: Option<Dimension>) -> Result<SlmParams> {
    let mut p = match name {
        "table4" => table4(),
        "table5" => table5(),
        "table6" => table6(),
        "table7" => table7(Dimension::Two),
        other => {
            return Err(Error::Input(format!(
                "unknown preset `{other}`: valid presets are {}",
                NAMES.join(", ")
            )));
        }
    };
    if let Some(d) = dimension {
        if name == "table7" {
            p = table7(d);
        } else {
            p.dimension = d;
            if p.width == 0.0 {
                p.width = 3.0 * CM;
            }
            if p.feeder_opening == 0.0 {
                p.feeder_opening = 0.8 * CM;
            }
        }
    }
    p.validated(&format!("preset {name}"))
}

fn numerics(end_time: f64, times: &[f64]) -> Numerics {
    Numerics {
        end_time,
        output_times: times.to_vec(),
        ..Numerics::default()
    }
}

/// Table 4: 2D model validation (Fig. 16).
pub fn table4() -> SlmParams {
    SlmParams {
        dimension: Dimension::Two,
        mixing_ratio: 0.2,
        feed_rate: 42.0 * CM3,
        layer_thickness: 0.5 * CM,
        heap_length: 30.0 * CM,
        width: 10.0 * CM,
        feeder_opening: 0.0,
        repose_angle: 30.0,
        penetration: Penetration::Given(0.12 * CM),
        velocity_ratio: 0.2,
        packing_rate: 0.01 * CM,
        voidage_remained: 0.2,
        voidage_segregating: 0.5,
        voidage_separated: 0.5,
        voidage_packed: 0.5,
        numerics: numerics(4.0, &[1.0, 2.0, 3.0, 4.0]),
    }
}

/// Table 5: 3D model validation (Fig. 17).
pub fn table5() -> SlmParams {
    SlmParams {
        dimension: Dimension::Three,
        mixing_ratio: 0.2,
        feed_rate: 30.0 * CM3,
        layer_thickness: 0.5 * CM,
        heap_length: 30.0 * CM,
        width: 0.0,
        feeder_opening: 5.0 * CM,
        repose_angle: 30.0,
        penetration: Penetration::Given(0.032 * CM),
        velocity_ratio: 0.15,
        packing_rate: 0.01 * CM,
        voidage_remained: 0.4,
        voidage_segregating: 0.35,
        voidage_separated: 0.4,
        voidage_packed: 0.4,
        numerics: numerics(8.0, &[2.0, 4.0, 6.0, 8.0]),
    }
}

/// Table 6: effect of process parameters (Figs. 18–25).
pub fn table6() -> SlmParams {
    SlmParams {
        dimension: Dimension::Two,
        mixing_ratio: 0.2,
        feed_rate: 42.0 * CM3,
        layer_thickness: 0.5 * CM,
        heap_length: 30.0 * CM,
        width: 10.0 * CM,
        feeder_opening: 0.0,
        repose_angle: 30.0,
        penetration: Penetration::Given(0.10 * CM),
        velocity_ratio: 0.2,
        packing_rate: 0.0,
        voidage_remained: 0.5,
        voidage_segregating: 0.5,
        voidage_separated: 0.5,
        voidage_packed: 0.5,
        numerics: numerics(4.0, &[1.0, 2.0, 3.0, 4.0]),
    }
}

/// Table 7: 2D vs 3D comparison (Figs. 26–29), in the given dimension.
pub fn table7(dimension: Dimension) -> SlmParams {
    SlmParams {
        dimension,
        mixing_ratio: 0.3,
        feed_rate: 20.0 * CM3,
        layer_thickness: 0.3 * CM,
        heap_length: 30.0 * CM,
        width: 3.0 * CM,
        feeder_opening: 0.8 * CM,
        repose_angle: 30.0,
        penetration: Penetration::Given(0.05 * CM),
        velocity_ratio: 0.1,
        packing_rate: 0.01 * CM,
        voidage_remained: 0.4,
        voidage_segregating: 0.35,
        voidage_separated: 0.4,
        voidage_packed: 0.4,
        numerics: numerics(6.0, &[1.5, 3.0, 4.5, 6.0]),
    }
}
