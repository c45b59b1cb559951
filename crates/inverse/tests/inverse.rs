//! The inverse layer on the plant: design, numerical faults and the parsers under fuzzing.

mod catalogue;
mod coverage;
mod design;
mod numerical_faults;
mod parser_fuzz;
mod prediction;
mod selection;
