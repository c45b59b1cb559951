//! Reports.
pub mod map;
pub mod regress;
