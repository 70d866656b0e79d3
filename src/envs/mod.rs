pub mod cartpole;
pub mod expert;
pub mod fetch;
pub mod gridworld;
pub mod gridworlds;
pub mod hammer;
pub mod tape;
pub mod vec;
