//! What an env's observations and actions are ([`Spaces`]): what the
//! algorithms size their networks by. Every env states its own
//! (`envs::vec::Env::spaces`); each env config states those of the env it makes.

/// What an env's observations and actions are: what an algorithm sizes its
/// networks by.
#[derive(Debug, Clone, PartialEq)]
pub struct Spaces {
    /// The observation: a flat `f32` vector of this length (a goal env's
    /// observation part, without its goals).
    pub obs_dim: usize,
    pub action: ActionSpace,
    /// A goal env (Fetch): the length of the achieved and of the desired goal,
    /// which come beside the observation.
    pub goal_dim: Option<usize>,
}

/// An env's actions.
#[derive(Debug, Clone, PartialEq)]
pub enum ActionSpace {
    /// An index in `0..n`.
    Discrete(usize),
    /// A vector with each entry in `[low[i], high[i]]`.
    Continuous { low: Vec<f32>, high: Vec<f32> },
}

impl ActionSpace {
    /// `[-1, 1]` in each of `dim` entries (the hammer's and Fetch's actions).
    pub fn unit_box(dim: usize) -> Self {
        ActionSpace::Continuous { low: vec![-1.0; dim], high: vec![1.0; dim] }
    }

    /// The number of actions (discrete) or the action's length (continuous).
    pub fn dim(&self) -> usize {
        match self {
            ActionSpace::Discrete(n) => *n,
            ActionSpace::Continuous { low, .. } => low.len(),
        }
    }

    pub fn is_discrete(&self) -> bool {
        matches!(self, ActionSpace::Discrete(_))
    }

    /// Whether `action` (an index as one value, or a vector) is one of this space's.
    pub fn contains(&self, action: &[f32]) -> bool {
        match self {
            ActionSpace::Discrete(n) => {
                matches!(action, [a] if a.fract() == 0.0 && *a >= 0.0 && (*a as usize) < *n)
            }
            ActionSpace::Continuous { low, high } => {
                action.len() == low.len() && action.iter().zip(low.iter().zip(high)).all(|(a, (l, h))| l <= a && a <= h)
            }
        }
    }
}
