//! Grasp geometry, above the learner and below the scenario: which contacts hold an
//! object in force closure ([`closure`]) and how well ([`quality`], ε).

pub mod closure;
pub mod quality;
