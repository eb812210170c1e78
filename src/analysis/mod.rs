//! Analysis shared by every engine: sampling boxes along the heap line, the
//! segregation index (Eqs. 94–95), the angle of repose, fine-fraction profiles.

pub mod ensemble;
pub mod equivalence;
pub mod heap;
pub mod report;
pub mod segregation;
pub mod stats;
