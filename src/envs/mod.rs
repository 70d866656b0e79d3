pub mod gridworld;
pub mod expert;
pub mod hammer;
