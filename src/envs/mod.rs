pub mod cartpole;
pub mod expert;
pub mod gridworld;
pub mod gridworlds;
pub mod hammer;
pub mod tape;
