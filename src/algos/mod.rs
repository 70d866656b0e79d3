pub mod ac;
pub mod ppo;
pub mod q_learning;
