//! gbm-calibrate: a 2-D grain-based model of brittle rock, its laboratory tests, and the
//! machinery to calibrate it against laboratory data.
//!
//! Layers, each usable alone: [`specimen`] (geometry) → [`model`] (grains, contacts, contact
//! law) → [`solver`] (explicit quasi-static integration, boundary conditions) → [`lab`]
//! (laboratory tests) → [`analysis`] (properties) → [`output`] (files); [`targets`] (what
//! to match) → [`calibrate`] (the search, its evidence and records) and [`diagnosis`] (what
//! the fit leaves out), which know nothing of each other → [`pipeline`] (the whole command).
//! [`farm`] runs a batch of independent simulations, on threads or MPI ranks.

pub mod calibrate;
pub mod diagnosis;
pub mod error;
pub mod farm;
pub mod flow;
pub mod lab;
pub mod model;
pub mod output;
pub mod pipeline;
pub mod random;
pub mod solver;
pub mod specimen;
pub mod synth;
pub mod targets;
