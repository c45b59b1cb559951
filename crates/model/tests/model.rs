//! The plant against independent checks, balances, limits and wide machine ranges
//! (`no_alloc` stays its own binary: it installs a counting global allocator).

mod cycle;
mod independent;
mod mutants;
mod physics;
mod properties;
mod seal;
mod steady_start;
