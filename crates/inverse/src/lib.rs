//! Inverse problems on the plant.
