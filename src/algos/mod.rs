pub mod a2c;
pub mod ac;
pub mod ddpg_her;
pub mod dqn;
pub mod policy_iteration;
pub mod ppo;
pub mod q_learning;
pub mod tabular;
