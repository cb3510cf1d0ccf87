//! # jetsph-core
//!
//! Weakly compressible smoothed particle hydrodynamics after Reichl et al., "Smooth particle
//! hydrodynamics modelling of vertical jet impingement": momentum with Monaghan's artificial
//! viscosity (eq. 1), continuity density (eq. 3), the cubic spline kernel, the Tait equation of
//! state (eq. 4), repulsive Lennard-Jones walls (eq. 5), adaptive Runge-Kutta-Fehlberg stepping,
//! nozzle inflow and outflow. One source serves 2D and 3D through `const D: usize`.
//!
//! The entry point for programs is [`run_case`]; [`case::Case`] parses the case format;
//! [`simulation::Simulation`] is the solver itself, for tests and benchmarks.

pub mod case;
pub mod continuum_surface_force;
pub mod convergence;
mod driver;
pub mod equation_of_state;
pub mod estimate;
pub mod fluid_rates;
pub mod gauges;
pub mod integrators;
pub mod kernel;
mod lanes;
pub mod lennard_jones;
pub mod neighbours;
mod no_slip;
pub mod nozzle;
pub mod output;
pub mod particles;
pub mod process_memory;
pub mod run;
pub mod simulation;
pub mod statistics;
pub mod templates;
pub mod vector;

pub use case::{Case, CaseErrors, CaseLimits, FieldError};
pub use driver::run_case;
pub use run::{
    Control, FrameRecord, GaugeStats, Observer, Progress, RunOptions, RunStatus, Summary,
};
pub use vector::Vector;
