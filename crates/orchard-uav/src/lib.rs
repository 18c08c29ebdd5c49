//! The stages of the UAV yield pipeline (Hobart et al., Drones 2025, 9, 60), in the order the
//! data flows through them: ground filter ([`ground`]), clipping into blocks ([`clip`]), the red
//! colour filter ([`colour`]), apple detection ([`detect`]), the unseen crop ([`unseen`]), block
//! yield ([`yields`]), and calibration against harvest weights ([`calibrate`]).

pub mod calibrate;
pub mod clip;
pub mod colour;
pub mod detect;
pub mod ground;
pub mod unseen;
pub mod yields;
