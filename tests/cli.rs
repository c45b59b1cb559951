//! The `recovol` binary end to end. Every file of this folder is a module of this one test
//! binary, so that the suite links once (`cargo test --release --test cli MODULE::` runs one).

mod bad_inputs;
mod calibrate;
mod catalogue;
mod compare;
mod cycle;
mod golden;
mod interrupt;
mod interval;
mod layering;
mod map;
mod nightly;
mod optimize;
mod readme;
mod regress;
mod report;
mod schema;
mod serve;
mod simulate;
mod support;
mod terminal;
mod version;
