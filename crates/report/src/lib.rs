//! Reports.
pub mod html;
pub mod map;
pub mod plots;
pub mod regress;
pub mod signoff;
